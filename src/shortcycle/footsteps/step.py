"""A step as executed: timing, support foot, swing foot and its plan.

A step runs from the middle of one double support to the middle of the next
(paper Sec. 4.1). Its parts, in time:

``t_begin`` - first double support - ``t_lift`` - single support - ``t_land``
- last half double support - ``t_end``.

The first double support is half the double-support duration, or the longer
start duration when the step starts a walk from standing.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from shortcycle.footsteps.footstep import Pose2D, Side, wrap_angle
from shortcycle.parameters import LandingParameters
from shortcycle.swing.limits import SwingLimits, step_towards, within_limits
from shortcycle.swing.trajectory import SwingPlan

#: Upper bound on the retreats towards the previous target (2 m at 2.5 mm).
MAX_RETREATS = 1000


@dataclass(frozen=True)
class Step:
    """One step of the walk.

    Attributes:
        swing_side: The foot that swings.
        t_begin: Start time, mid double support (or start of the walk) [s].
        first_double_support: Duration of the double support before lift-off [s].
        single_support: Duration of the single support [s].
        last_double_support: Duration of the double support after landing [s].
        support: Pose of the support sole, world frame.
        swing_start: Pose of the swing sole before lift-off, world frame.
        target: Landing pose of the swing sole, world frame (yaw unwrapped
            to within pi of ``swing_start.yaw``).
        plan: Horizontal plan of the swing foot.
        ts: Time the horizontal swing motion starts [s].
        te: Time the horizontal swing motion ends; the landing is fixed after it [s].
        zmp_hold: Time at the beginning of the step during which the ZMP reference
            stays between the feet [s]: zero while walking; part of the start
            duration when the step starts a walk, so that preview control sees
            the ZMP shift coming before it begins.
    """

    swing_side: Side
    t_begin: float
    first_double_support: float
    single_support: float
    last_double_support: float
    support: Pose2D
    swing_start: Pose2D
    target: Pose2D
    plan: SwingPlan
    ts: float
    te: float
    zmp_hold: float = 0.0

    @property
    def support_side(self) -> Side:
        """The foot that stays on the floor."""
        return self.swing_side.other

    @property
    def t_lift(self) -> float:
        """Lift-off time [s]."""
        return self.t_begin + self.first_double_support

    @property
    def t_land(self) -> float:
        """Touch-down time [s]."""
        return self.t_lift + self.single_support

    @property
    def t_end(self) -> float:
        """End of the step, mid double support [s]."""
        return self.t_land + self.last_double_support

    @staticmethod
    def design(
        swing_side: Side,
        t_begin: float,
        first_double_support: float,
        single_support: float,
        last_double_support: float,
        support: Pose2D,
        swing_start: Pose2D,
        target: Pose2D,
        xy_start: float,
        xy_end: float,
        zmp_hold: float = 0.0,
    ) -> Step:
        """A step designed before its swing (spec Sec. 5, Fig. 8).

        Args:
            xy_start: Fraction of the single support after which x, y, yaw start moving.
            xy_end: Fraction of the single support at which x, y, yaw reach the landing.
            zmp_hold: See the class attribute [s].
        """
        t_lift = t_begin + first_double_support
        ts = t_lift + xy_start * single_support
        te = t_lift + xy_end * single_support
        target = unwrap_target(swing_start, target)
        plan = SwingPlan.pre_swing(ts, te, pose_vector(swing_start), pose_vector(target))
        return Step(
            swing_side,
            t_begin,
            first_double_support,
            single_support,
            last_double_support,
            support,
            swing_start,
            target,
            plan,
            ts,
            te,
            zmp_hold,
        )

    def with_target(
        self,
        target: Pose2D,
        t_now: float,
        limits: SwingLimits | None = None,
        retreat: NDArray[np.float64] | None = None,
    ) -> tuple[Step, bool]:
        """This step with a new landing, replanned at ``t_now`` [s] (spec Sec. 5).

        Before ``ts`` the pre-swing cubic is redesigned; between ``ts`` and
        ``te`` a cubic from the current position and velocity is planned. After
        ``te`` the landing cannot change and this step is returned unchanged.

        With ``limits``, a target whose cubic would exceed them moves towards
        the current (feasible) target by ``retreat`` (x, y [m], yaw [rad]) per
        try until the cubic is within the limits; the current target always
        is, being the same cubic.

        Returns:
            The step and True if the limits moved the target.
        """
        if t_now >= self.te:
            return self, False
        wanted = pose_vector(unwrap_target(self.swing_start, target))
        previous = pose_vector(self.target)
        step = retreat if retreat is not None else np.array(LandingParameters().retreat_step)
        candidate = wanted
        for tries in range(MAX_RETREATS):
            if np.abs(candidate - previous).max() < 1e-12:
                return self, tries > 0  # back at the current plan
            if t_now <= self.ts:
                plan = SwingPlan.pre_swing(self.ts, self.te, pose_vector(self.swing_start), candidate)
            else:
                plan = self.plan.replanned(t_now, candidate)
            if limits is None or within_limits(plan.cubic, self.support.yaw, limits):
                new = Pose2D(float(candidate[0]), float(candidate[1]), float(candidate[2]))
                return replace(self, target=new, plan=plan), tries > 0
            candidate = step_towards(candidate, previous, step)
        return self, True


def limit_design(step: Step, limits: SwingLimits, retreat: NDArray[np.float64]) -> tuple[Step, bool]:
    """A step designed before its swing, its landing drawn towards the swing start (no horizontal
    motion, always feasible) by ``retreat`` per try until the pre-swing cubic respects ``limits``.

    Returns:
        The step and True if its landing had to move.
    """
    if within_limits(step.plan.cubic, step.support.yaw, limits):
        return step, False
    start = pose_vector(step.swing_start)
    candidate = pose_vector(step.target)
    for _ in range(MAX_RETREATS):
        candidate = step_towards(candidate, start, retreat)
        plan = SwingPlan.pre_swing(step.ts, step.te, start, candidate)
        if within_limits(plan.cubic, step.support.yaw, limits) or np.abs(candidate - start).max() < 1e-12:
            target = Pose2D(float(candidate[0]), float(candidate[1]), float(candidate[2]))
            return replace(step, target=target, plan=plan), True
    return step, True


def pose_vector(pose: Pose2D) -> np.ndarray:
    """(x, y, yaw) of a pose as an array."""
    return np.array([pose.x, pose.y, pose.yaw])


def unwrap_target(start: Pose2D, target: Pose2D) -> Pose2D:
    """``target`` with its yaw moved by multiples of 2 pi to within pi of ``start.yaw``."""
    return Pose2D(target.x, target.y, start.yaw + wrap_angle(target.yaw - start.yaw))
