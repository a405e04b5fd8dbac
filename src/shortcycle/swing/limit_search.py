"""The farthest landing on a segment whose swing stays within the free-leg limits (paper
Sec. 6): in closed form, or by bisection to the limits' resolution. The steps of
:mod:`shortcycle.footsteps.step` search their landings with it."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from shortcycle.exceptions import InputError
from shortcycle.swing.limits import (
    SwingLimits,
    bisect_fraction,
    check_pose_limits,
    closed_form_fraction,
    within_limits,
)
from shortcycle.swing.trajectory import SwingPlan, Vector3, as_floats

Array = NDArray[np.float64]

#: How the landing is searched along its segment: the exact boundary of the limits
#: ("closed-form", checked by one evaluation of the limits, bisection if that check fails) or
#: bisection down to the resolution ("bisection").
Search = Literal["closed-form", "bisection"]

#: Relative slack of the limits (that of :func:`~shortcycle.swing.limits.within_limits`).
LIMIT_TOLERANCE = 1e-9


@dataclass(frozen=True)
class SegmentSearch:
    """The farthest point of a segment whose plan is within the limits.

    Attributes:
        fraction: Its fraction of the segment (0 the feasible end, 1 the wanted end).
        target: The landing there (x, y, yaw).
        plan: Its plan; None at fraction 0, where the plan is the one the search started from.
        evaluations: Limit checks made.
    """

    fraction: float
    target: Array
    plan: SwingPlan | None
    evaluations: int


def search_segment(
    feasible: Vector3,
    wanted: Vector3,
    build: Callable[[Vector3], SwingPlan],
    support_yaw: float,
    limits: SwingLimits,
    resolution: Array,
    search: Search = "closed-form",
    cubic: tuple[Vector3, Vector3, float] | None = None,
) -> SegmentSearch:
    """The farthest landing on the segment from ``feasible`` to ``wanted`` whose plan
    (``build(landing)``) is within ``limits`` in the frame of the support foot.

    The plan's cubic is affine in its landing, so its velocity and acceleration at each time are
    affine in the fraction ``s`` along the segment and each limit holds on an interval of ``s``
    around the feasible end: the feasible fractions are one interval [0, s*].

    * ``"closed-form"``: ``s*`` from :func:`~shortcycle.swing.limits.closed_form_fraction` for the
      cubic ``cubic = (start position, start velocity, duration)`` that ``build`` makes (from
      that state to the landing at rest), checked by one evaluation of the limits; if the check
      fails (it should not), bisection.
    * ``"bisection"``: bisection on ``s`` until its step moves no component by more than
      ``resolution`` (x, y [m], yaw [rad]), i.e. ``1 + ceil(log2(max |wanted - feasible| /
      resolution))`` evaluations; the result is feasible and within one resolution of ``s*``.

    The arithmetic is on plain floats (this runs every cycle on three components); ``build``
    is given ``wanted`` itself at ``s = 1``.
    """
    start, end = as_floats(feasible), as_floats(wanted)
    delta = [b - a for a, b in zip(start, end, strict=True)]
    plans: dict[float, SwingPlan] = {}

    def landing(s: float) -> Vector3:
        return wanted if s >= 1.0 else [a + s * d for a, d in zip(start, delta, strict=True)]

    def check(s: float) -> bool:
        plan = build(landing(s))
        plans[s] = plan
        return within_limits(plan.cubic, support_yaw, limits, LIMIT_TOLERANCE)

    evaluations = 0
    s: float | None = None
    if search == "closed-form":
        if cubic is None:
            raise InputError("search", "the closed form needs the cubic's start state and duration")
        check_pose_limits(limits)
        s_star = closed_form_fraction(
            np.array(start),
            np.array(end),
            np.asarray(cubic[0], dtype=float),
            np.asarray(cubic[1], dtype=float),
            float(cubic[2]),
            support_yaw,
            limits.velocity,
            limits.acceleration,
            LIMIT_TOLERANCE,
        )
        if s_star <= 0.0:
            return SegmentSearch(0.0, np.asarray(feasible, dtype=float), None, 0)
        evaluations = 1
        if check(s_star):
            s = s_star
    if s is None:
        step = np.array(delta)
        moving = np.abs(step) > 0.0
        s_resolution = float(np.min(resolution[moving] / np.abs(step[moving]))) if moving.any() else 1.0
        s, more = bisect_fraction(check, s_resolution)
        evaluations += more
    if s <= 0.0:
        return SegmentSearch(0.0, np.asarray(feasible, dtype=float), None, evaluations)
    return SegmentSearch(s, np.asarray(landing(s), dtype=float), plans[s], evaluations)
