"""Foot placement adjustment, paper Sec. 7 (eqs. 16-20): a landing shift from the ZMP error.

If the generated multibody ZMP leaves the circle of radius ptor around its target, the
target ZMP must move by Δp (eq. 20); the ZMP reference can next move at the touch-down of
a step, ``l`` samples ahead, and preview control answers a reference change there through
its preview gain (eqs. 16-18), so the landing moves by ``Δp / (C B Gp(l))`` with the sign
of eq. (8).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from shortcycle.footsteps.step import Step

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LandingShift:
    """A landing shift asked for by the adjustment.

    Attributes:
        t_begin: Start time of the step whose landing moves [s].
        shift: Landing shift (x, y) [m], world frame.
        error: The ZMP error that asked for it [m].
    """

    t_begin: float
    shift: Array
    error: float


def worst_error(errors: Array) -> Array:
    """The largest ZMP error (x, y) [m] of ``errors`` (m, 2), eq. (19)."""
    # the norms as np.linalg.norm computes them, without its wrapper (every cycle)
    return np.asarray(errors[int(np.sqrt(np.add.reduce(errors * errors, axis=1)).argmax())])


def worst_size(errors: Array) -> float:
    """The size [m] of the largest ZMP error of ``errors`` (m, 2), eq. (19)."""
    return float(np.linalg.norm(worst_error(errors)))


def zmp_change(error: Array, tolerance: float) -> Array | None:
    """Δp of eq. (20): the change of the target ZMP [m] that brings ``error`` [m] back onto
    the circle of radius ``tolerance`` [m]; None while the error is inside it."""
    size = float(np.linalg.norm(error))
    if not size > tolerance:
        return None
    return np.asarray(-(error - tolerance * error / size))


def placement_adjustment(
    errors: Array,
    tolerance: float,
    steps: tuple[Step, ...],
    t0: float,
    cycle: float,
    dt: float,
    preview_gains: Array,
    CB: float,
    following: Step | None = None,
) -> LandingShift | None:
    """The landing shift of eqs. (16)-(20) for the ZMP errors of a cycle, or None.

    Args:
        errors: Generated ZMP minus target [m] at the samples checked, shape (m, 2).
        tolerance: ptor [m].
        steps: The committed steps, in order; the last is the one in progress.
        t0: Start of the cycle [s].
        cycle: Cycle length s [s].
        dt: Sampling period T [s].
        preview_gains: Gp(1..N) of the main pass at this cycle's CoM height.
        CB: ``C B`` of the cart-table model (eq. 1) at that height.
        following: The step the timeline takes after the one in progress, if any.

    The target ZMP can next change at the landing of the step in progress (until ``te``)
    or, later in the single support, at the one after it, ``following``: ``l`` is the
    sample of that touch-down, where the reference starts to move towards the new foot.
    Without a step right after it in the timeline (the walk stops), or with that touch-down
    beyond the preview, no landing can move.
    """
    error = worst_error(errors)
    delta_p = zmp_change(error, tolerance)
    if delta_p is None or not steps:
        return None
    step = steps[-1]
    if t0 + cycle >= step.te:  # this landing is fixed: move the next one
        if following is None:
            return None
        t_begin, t_change = following.t_begin, following.t_land
    else:
        t_begin, t_change = step.t_begin, step.t_land
    l = max(round((t_change - t0) / dt), 1)
    if l > preview_gains.shape[0]:
        return None  # a touch-down beyond the preview: Gp(l) ~ 0, no landing answers now
    shift = -delta_p / (CB * preview_gains[l - 1])  # eqs. (16)-(18), with the sign of eq. (8)
    if not np.all(np.isfinite(shift)):
        return None
    return LandingShift(t_begin, shift, float(np.linalg.norm(error)))
