"""The values the whole-body stage (:mod:`shortcycle.generation.whole_body_stage`) takes and
gives: its state from cycle to cycle, the whole-body references of a cycle, its results."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from shortcycle.generation.segment import CoMState
from shortcycle.generation.values import Refrozen
from shortcycle.robot.still_joints import LockedModel

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class TorsoState(Refrozen):
    """Horizontal pelvis state, world frame: position [m], velocity [m/s], acceleration [m/s²], each (2,)."""

    position: Array
    velocity: Array
    acceleration: Array


@dataclass(frozen=True, eq=False)
class SampleReferences(Refrozen):
    """References of one sample: torso (x, y) [m], pelvis roll, pitch, yaw [rad], soles
    (2, 4) [m, rad], upper-body joints [rad]."""

    torso: Array
    rpy: Array
    feet: Array
    upper: Array


@dataclass(frozen=True, eq=False)
class StagePlan(Refrozen):
    """The torso and the main pass of the last cycle, over its samples from the cycle's
    start: what the next cycle starts its torso guess from, and what a continuation plays.

    Attributes:
        torso: Torso (x, y) [m], world frame, shape (K + 1, 2).
        com: Preview CoM (x, y) of the main pass [m], world frame, shape (K + 1, 2).
        jerk: CoM jerk of the main pass [m/s³], shape (K, 2).
    """

    torso: Array
    com: Array
    jerk: Array

    def moved(self, delta: Array) -> StagePlan:
        """The plan with its torso moved by ``delta`` [m] (x, y)."""
        return StagePlan(self.torso + delta, self.com, self.jerk)

    def com_rates(self, n: int, T: float) -> tuple[Array, Array]:
        """The velocity [m/s] and acceleration [m/s²] (x, y) of the plan's CoM at its samples
        ``n .. 2n - 1`` (those a cycle continued from it emits, ``T`` [s] apart), by central
        differences of :attr:`com` (held beyond its end), each shape (n, 2)."""
        c = advanced(self.com, n - 1)[: n + 2]  # samples n - 1 .. 2n
        velocity = (c[2:] - c[:-2]) / (2.0 * T)
        acceleration = (c[2:] - 2.0 * c[1:-1] + c[:-2]) / (T * T)
        return velocity, acceleration

    def advanced(self, n: int) -> StagePlan:
        """The plan seen from ``n`` samples later, as a continued cycle leaves it: beyond its
        end the torso and the CoM are held, as the continuation holds the torso, so the jerk
        there is zero."""
        return StagePlan(advanced(self.torso, n), advanced(self.com, n), advanced(self.jerk, n, hold=False))


def advanced(a: Array, n: int, hold: bool = True) -> Array:
    """Rows of ``a`` (one per sample) seen from ``n`` samples later: the first ``n`` dropped,
    the last repeated after the end (``hold``) or zeros; the shape kept."""
    n = min(n, a.shape[0])
    pad = np.repeat(a[-1:], n, axis=0) if hold else np.zeros((n, *a.shape[1:]))
    return np.concatenate([a[n:], pad])


@dataclass(frozen=True, eq=False)
class StageState(Refrozen):
    """What the whole-body stage hands from one cycle to the next.

    Attributes:
        torso: Torso state at the next connection.
        q_previous: Configuration of the last emitted sample (pinocchio order, quaternion
            x, y, z, w), the sample before the next cycle's first for finite differences.
        last_sample: References of that sample (to solve it again for a torso shift).
        model_error: Multibody minus cart-table ZMP of the last cycle, shifted to the next
            [m], shape (K, 2), or None (module doc).
        plan: The last cycle's torso and main pass, or None before the first cycle.
    """

    torso: TorsoState
    q_previous: Array
    last_sample: SampleReferences
    model_error: Array | None = None
    plan: StagePlan | None = None


@dataclass(frozen=True, eq=False)
class BodyReferences:
    """Whole-body references of one cycle, at samples k = 0..K and four extra rows.

    Attributes:
        feet: Sole (x, y, z, yaw), shape (K + 5, 2, 4); the last four rows
            are at t0 + Δt, t0 - Δt, tn + Δt and tn - Δt, with tn = t0 + s the
            next connection time.
        rpy: Pelvis roll, pitch, yaw [rad], shape (K + 5, 3).
        upper: Upper-body joints [rad], shape (K + 5, n_upper).
        pelvis_height: Pelvis height [m].
    """

    feet: Array
    rpy: Array
    upper: Array
    pelvis_height: float

    def extra_rows(self, at_next: bool) -> tuple[int, int]:
        """Rows of (t + Δt, t - Δt) for t = t0, or for t = tn when ``at_next``."""
        first = self.feet.shape[0] - (2 if at_next else 4)
        return first, first + 1

    def sample(self, row: int, torso: Array) -> SampleReferences:
        """The references of sample ``row`` with the torso at ``torso`` [m]."""
        return SampleReferences(
            torso.copy(), self.rpy[row].copy(), self.feet[row].copy(), self.upper[row].copy()
        )


@dataclass(frozen=True, eq=False)
class WholeBodyResult:
    """What the whole-body stage hands back for the emitted samples.

    Attributes:
        q: Corrected configurations at the emitted samples, shape (n, nq).
        zmp_gen: Multibody ZMP of the corrected motion, step (i) [m], shape (n, 2).
        zmp_main: Multibody ZMP of the uncorrected main pass, step (f) [m], shape (n, 2).
        zmp_ahead: The same for the next few samples after the segment [m], shape (LOOK_AHEAD, 2).
        com: Multibody CoM of ``q`` [m], shape (n, 3).
        correction: Torso correction ΔQh of step (g) [m], shape (n, 2).
        clamped: Whether a leg was out of reach at any sample of the cycle's motion: the main
            pass's, whose multibody ZMP (f) computes, or the corrected one (h) (not the guesses
            the torso is found from).
        model_error_now: Multibody minus cart-table ZMP of this cycle [m], shape (K, 2), or None.
        state: The stage's state for the next cycle.
    """

    q: Array
    zmp_gen: Array
    zmp_main: Array
    zmp_ahead: Array
    com: Array
    correction: Array
    clamped: bool
    model_error_now: Array | None
    state: StageState


@dataclass(frozen=True, eq=False)
class StartState:
    """Steps (c)(d): the CoM state for preview control (its jerk memory set by the caller),
    the CoM height zh [m], the ratio ρ measured there, and the model every whole-body batch
    of the cycle uses (the upper-body joints still over its references locked)."""

    com: CoMState
    zh: float
    ratio: Array
    locked: LockedModel
