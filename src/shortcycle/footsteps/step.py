"""A step as executed: timing, support foot, swing foot and its plan.

A step runs from the middle of one double support to the middle of the next
(paper Sec. 4.1). Its parts, in time:

``t_begin`` - first double support - ``t_lift`` - single support - ``t_land``
- last half double support - ``t_end``.

The first double support is half the double-support duration, or the longer
start duration when the step starts a walk from standing.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from shortcycle.footsteps.footstep import Pose2D, Side, wrap_angle
from shortcycle.parameters import LandingParameters
from shortcycle.swing.limit_search import LIMIT_TOLERANCE, Search, search_segment
from shortcycle.swing.limits import SwingLimits, within_limits
from shortcycle.swing.trajectory import Descent, SwingPlan, Vector3

Array = NDArray[np.float64]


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
        descent: The way down of the swing foot if its touch-down was brought forward in
            the air (:meth:`landing_sooner`), or None.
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
    descent: Descent | None = None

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
        plan = SwingPlan.pre_swing(ts, te, pose_tuple(swing_start), pose_tuple(target))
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

    def landing_at(self, target: Pose2D, plan: SwingPlan) -> Step:
        """This step landing at ``target`` along ``plan`` (its timing unchanged)."""
        return Step(
            self.swing_side,
            self.t_begin,
            self.first_double_support,
            self.single_support,
            self.last_double_support,
            self.support,
            self.swing_start,
            target,
            plan,
            self.ts,
            self.te,
            self.zmp_hold,
            self.descent,
        )

    def landing_sooner(
        self,
        t_now: float,
        t_land: float,
        step_height: float,
        xy_end: float,
        limits: SwingLimits,
        clearance: float = 0.0,
    ) -> Step | None:
        """This step touching down at ``t_land`` [s] instead, decided at ``t_now`` [s], on the
        same landing (beyond the paper: the step timing adjustment of
        :mod:`shortcycle.generation.step_timing`).

        The single support ends at ``t_land``; the horizontal motion reaches the landing at
        ``te = t_lift + xy_end * single support`` (``xy_end``: the design's fraction of the
        single support), replanned from the foot's state at ``t_now``, or designed again at
        rest if it has not begun (from the same fraction of the shorter single support). In
        the air, the sole goes on from its height and vertical velocity at ``t_now``
        (:class:`~shortcycle.swing.trajectory.Descent`, ``step_height`` [m] its peak, rising
        to ``clearance`` [m] first if below it on the way up); before lift-off the whole swing
        is the shorter one.

        Returns:
            The step, or None if ``t_land`` is not sooner, if ``te`` would not lie after
            ``t_now``, if the replanned motion exceeds the free-leg ``limits``, or if the
            touch-down was brought forward in the air already.
        """
        if not t_now < t_land < self.t_land or self.descent is not None:
            return None
        single_support = t_land - self.t_lift
        te = self.t_lift + xy_end * single_support
        if te <= t_now:
            return None
        target = pose_tuple(self.target)
        if t_now <= self.ts:
            ts = max(t_now, self.t_lift + (self.ts - self.t_lift) * single_support / self.single_support)
            plan = SwingPlan.pre_swing(ts, te, pose_tuple(self.swing_start), target)
        else:
            ts = self.ts
            plan = self.plan.replanned(t_now, target, te=te)
        if not within_limits(plan.cubic, self.support.yaw, limits, LIMIT_TOLERANCE):
            return None
        descent = None
        if t_now > self.t_lift:
            descent = Descent.at(t_now, self.t_lift, self.t_land, t_land, step_height, clearance)
        return dataclasses.replace(
            self, single_support=single_support, plan=plan, ts=ts, te=te, descent=descent
        )

    def with_target(
        self,
        target: Pose2D,
        t_now: float,
        limits: SwingLimits | None = None,
        retreat: NDArray[np.float64] | None = None,
        search: Search = "closed-form",
    ) -> tuple[Step, bool]:
        """This step with a new landing, replanned at ``t_now`` [s] (spec Sec. 5).

        See :meth:`retarget`, of which this is the step and the ``limited`` flag; ``retreat`` is
        its ``resolution``.

        Returns:
            The step and True if the limits moved the target.
        """
        result = self.retarget(target, t_now, limits, retreat, search)
        return result.step, result.limited

    def retarget(
        self,
        target: Pose2D,
        t_now: float,
        limits: SwingLimits | None = None,
        resolution: NDArray[np.float64] | None = None,
        search: Search = "closed-form",
    ) -> LimitSearch:
        """This step with a new landing, replanned at ``t_now`` [s] (spec Sec. 5).

        Before ``ts`` the pre-swing cubic is redesigned; between ``ts`` and
        ``te`` a cubic from the current position and velocity is planned. After
        ``te`` the landing cannot change and this step is returned unchanged.

        With ``limits``, a target whose cubic would exceed them is moved back
        along the segment towards the current target (feasible, being the same
        cubic), to the farthest point whose cubic is within the limits
        (:func:`search_segment`): exactly with ``search="closed-form"`` (one
        evaluation of the limits), to within ``resolution`` (x, y [m], yaw [rad];
        default ``LandingParameters().retreat_step``) with ``"bisection"``.
        """
        if t_now >= self.te:
            return LimitSearch(self, False, 0.0, 0)
        wanted = pose_tuple(unwrap_target(self.swing_start, target))
        previous = pose_tuple(self.target)
        if all(abs(a - b) < 1e-12 for a, b in zip(wanted, previous, strict=True)):
            return LimitSearch(self, False, 1.0, 0)
        p0: Vector3
        v0: Vector3
        if t_now <= self.ts:
            start = pose_tuple(self.swing_start)

            def build(candidate: Vector3) -> SwingPlan:
                return SwingPlan.pre_swing(self.ts, self.te, start, candidate)

            p0, v0, duration = start, (0.0, 0.0, 0.0), self.te - self.ts
        else:
            p0, v0 = self.plan.state(t_now)
            duration = self.plan.cubic.t1 - t_now

            def build(candidate: Vector3) -> SwingPlan:
                return self.plan.replanned(t_now, candidate, (p0, v0))

        if limits is None:
            plan = build(wanted)
            return LimitSearch(self.landing_at(_pose(wanted), plan), False, 1.0, 0)
        found = search_segment(
            previous,
            wanted,
            build,
            self.support.yaw,
            limits,
            _resolution(resolution),
            search,
            (p0, v0, duration),
        )
        if found.plan is None:
            return LimitSearch(self, True, 0.0, found.evaluations)
        step = self.landing_at(_pose(found.target), found.plan)
        return LimitSearch(step, found.fraction < 1.0, found.fraction, found.evaluations)


@dataclass(frozen=True)
class LimitSearch:
    """A step whose landing was searched under the free-leg limits.

    Attributes:
        step: The step with the landing found.
        limited: True if the limits moved the landing away from the one wanted.
        fraction: Where the landing lies on the segment from the previous (feasible) landing, 0,
            to the wanted one, 1.
        evaluations: Limit checks the search made (each builds a cubic and compares its peaks).
    """

    step: Step
    limited: bool
    fraction: float
    evaluations: int


def limit_design(
    step: Step, limits: SwingLimits, retreat: NDArray[np.float64], search: Search = "closed-form"
) -> tuple[Step, bool]:
    """A step designed before its swing, its landing drawn back towards the swing start until
    the pre-swing cubic respects ``limits`` (see :func:`search_design`; ``retreat`` is its
    ``resolution``).

    Returns:
        The step and True if its landing had to move.
    """
    result = search_design(step, limits, retreat, search)
    return result.step, result.limited


def search_design(
    step: Step, limits: SwingLimits, resolution: NDArray[np.float64], search: Search = "closed-form"
) -> LimitSearch:
    """A step designed before its swing, its landing moved, if its pre-swing cubic exceeds
    ``limits``, to the farthest point of the segment from the swing start (no horizontal motion,
    always feasible) to the landing whose cubic respects them (:func:`search_segment`)."""
    start = pose_tuple(step.swing_start)
    wanted = pose_tuple(step.target)
    if all(abs(b - a) < 1e-12 for a, b in zip(start, wanted, strict=True)):
        return LimitSearch(step, False, 1.0, 0)

    def build(candidate: Vector3) -> SwingPlan:
        if candidate is wanted:
            return step.plan
        return SwingPlan.pre_swing(step.ts, step.te, start, candidate)

    found = search_segment(
        start,
        wanted,
        build,
        step.support.yaw,
        limits,
        _resolution(resolution),
        search,
        (start, (0.0, 0.0, 0.0), step.te - step.ts),
    )
    if found.fraction >= 1.0:
        return LimitSearch(step, False, 1.0, found.evaluations)
    plan = found.plan if found.plan is not None else SwingPlan.pre_swing(step.ts, step.te, start, start)
    limited = step.landing_at(_pose(found.target), plan)
    return LimitSearch(limited, True, found.fraction, found.evaluations)


def _resolution(resolution: NDArray[np.float64] | None) -> Array:
    if resolution is None:
        return np.array(LandingParameters().retreat_step, dtype=float)
    return np.asarray(resolution, dtype=float)


def _pose(vector: Vector3) -> Pose2D:
    return Pose2D(float(vector[0]), float(vector[1]), float(vector[2]))


def pose_vector(pose: Pose2D) -> np.ndarray:
    """(x, y, yaw) of a pose as an array."""
    return np.array([pose.x, pose.y, pose.yaw])


def pose_tuple(pose: Pose2D) -> tuple[float, float, float]:
    """(x, y, yaw) of a pose."""
    return pose.x, pose.y, pose.yaw


def unwrap_target(start: Pose2D, target: Pose2D) -> Pose2D:
    """``target`` with its yaw moved by multiples of 2 pi to within pi of ``start.yaw``."""
    return Pose2D(target.x, target.y, start.yaw + wrap_angle(target.yaw - start.yaw))
