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
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from shortcycle.exceptions import InputError
from shortcycle.footsteps.footstep import Pose2D, Side, wrap_angle
from shortcycle.parameters import LandingParameters
from shortcycle.swing.limits import (
    SwingLimits,
    bisect_fraction,
    largest_fraction,
    mean_velocity_bounds,
    support_frame,
    within_limits,
)
from shortcycle.swing.trajectory import Descent, SwingPlan, Vector3, as_floats

Array = NDArray[np.float64]

#: How the landing is searched along its segment: the exact boundary of the limits
#: ("closed-form", checked by one evaluation of the limits, bisection if that check fails) or
#: bisection down to the resolution ("bisection").
Search = Literal["closed-form", "bisection"]

#: Relative slack of the limits (that of :func:`~shortcycle.swing.limits.within_limits`).
LIMIT_TOLERANCE = 1e-9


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

    * ``"closed-form"``: ``s*`` from :func:`~shortcycle.swing.limits.mean_velocity_bounds` for the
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
        p0, v0, duration = as_floats(cubic[0]), as_floats(cubic[1]), cubic[2]
        v0_support = support_frame(v0, support_yaw)
        w_feasible = support_frame([(a - p) / duration for a, p in zip(start, p0, strict=True)], support_yaw)
        w_wanted = support_frame([(b - p) / duration for b, p in zip(end, p0, strict=True)], support_yaw)
        lo, hi = mean_velocity_bounds(v0_support, duration, limits)
        s_star = largest_fraction(w_feasible, w_wanted, lo, hi)
        if s_star < 1.0:  # the wanted landing is still taken if within the limits' slack
            lo, hi = mean_velocity_bounds(v0_support, duration, limits, 1.0 + 0.5 * LIMIT_TOLERANCE)
            if largest_fraction(w_feasible, w_wanted, lo, hi) >= 1.0:
                s_star = 1.0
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
