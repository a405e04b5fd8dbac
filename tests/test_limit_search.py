"""The search of a landing within the free-leg limits (Table 2) along the segment from the
previous, feasible landing to the wanted one: closed form and bisection, against the paper's
fixed-step retreat (a copy of the previous implementation, kept here as the reference) and
against dense sampling of the cubics."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pytest

from shortcycle.footsteps.footstep import Pose2D, Side
from shortcycle.footsteps.step import Step, pose_vector, search_design
from shortcycle.parameters import LandingParameters
from shortcycle.swing.cubic import evaluate_cubic, hermite_cubic
from shortcycle.swing.limits import SwingLimits, bisect_fraction, mean_velocity_bounds, within_limits
from shortcycle.swing.trajectory import SwingPlan

REGION = LandingParameters()
LIMITS = SwingLimits.of(REGION.max_velocity, REGION.max_acceleration)
RESOLUTION = np.array(REGION.retreat_step)
METHODS = ("closed-form", "bisection")


# -- the reference: the fixed-step retreat of the paper, as implemented before ------------------


def _step_towards(value: np.ndarray, goal: np.ndarray, step: np.ndarray) -> np.ndarray:
    return value + np.clip(goal - value, -step, step)


def old_with_target(step: Step, wanted: np.ndarray, t_now: float, retreat: np.ndarray) -> tuple[Step, int]:
    """Step.with_target before the search: retreat towards the previous target by ``retreat`` per
    component and try, up to 1000 tries. Returns the step and the number of limit checks."""
    previous = pose_vector(step.target)
    candidate = wanted
    checks = 0
    for _ in range(1000):
        if np.abs(candidate - previous).max() < 1e-12:
            return step, checks
        if t_now <= step.ts:
            plan = SwingPlan.pre_swing(step.ts, step.te, pose_vector(step.swing_start), candidate)
        else:
            plan = step.plan.replanned(t_now, candidate)
        checks += 1
        if within_limits(plan.cubic, step.support.yaw, LIMITS):
            return replace(step, target=Pose2D(*map(float, candidate)), plan=plan), checks
        candidate = _step_towards(candidate, previous, retreat)
    return step, checks


def old_limit_design(step: Step, retreat: np.ndarray) -> tuple[Step, int]:
    """limit_design before the search: the landing drawn towards the swing start by ``retreat``
    per try. Returns the step and the number of limit checks."""
    checks = 1
    if within_limits(step.plan.cubic, step.support.yaw, LIMITS):
        return step, checks
    start = pose_vector(step.swing_start)
    candidate = pose_vector(step.target)
    for _ in range(1000):
        candidate = _step_towards(candidate, start, retreat)
        plan = SwingPlan.pre_swing(step.ts, step.te, start, candidate)
        checks += 1
        if within_limits(plan.cubic, step.support.yaw, LIMITS) or np.abs(candidate - start).max() < 1e-12:
            return replace(step, target=Pose2D(*map(float, candidate)), plan=plan), checks
    return step, checks


# -- independent checks ----------------------------------------------------------------------------


def densely_within_limits(plan: SwingPlan, support_yaw: float, samples: int = 4001) -> bool:
    """The active cubic's velocity and acceleration, sampled densely and turned into the support
    frame, within the limits (sampling never overestimates a peak)."""
    c = plan.cubic
    t = np.linspace(c.t0, c.t1, samples)
    cos, sin = math.cos(support_yaw), math.sin(support_yaw)
    turn = np.array([[cos, sin, 0.0], [-sin, cos, 0.0], [0.0, 0.0, 1.0]])
    v = np.abs(evaluate_cubic(c, t, 1) @ turn.T).max(axis=0)
    a = np.abs(evaluate_cubic(c, t, 2) @ turn.T).max(axis=0)
    return bool(np.all(v <= LIMITS.velocity * (1 + 1e-9)) and np.all(a <= LIMITS.acceleration * (1 + 1e-9)))


def fraction_resolution(delta: np.ndarray) -> float:
    """The step in the fraction along ``delta`` that moves no component by more than the resolution."""
    moving = np.abs(delta) > 0.0
    return float(np.min(RESOLUTION[moving] / np.abs(delta[moving])))


def box_fraction(point: np.ndarray, previous: np.ndarray, delta: np.ndarray) -> float:
    """How far along the segment ``previous + s delta`` the box between ``previous`` and ``point``
    reaches: the largest s with every component of the segment point between the two."""
    moving = np.abs(delta) > 0.0
    towards = np.sign(point - previous)[moving] * np.sign(delta[moving])
    reach = np.where(towards > 0, np.abs(point - previous)[moving] / np.abs(delta[moving]), 0.0)
    return float(min(1.0, reach.min()))


# -- random cases ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    step: Step  # with a feasible plan (designed, limited by the reference, perhaps replanned)
    t_now: float
    wanted: np.ndarray  # x, y, yaw, yaw within pi of the swing start

    @property
    def previous(self) -> np.ndarray:
        return pose_vector(self.step.target)

    @property
    def delta(self) -> np.ndarray:
        return self.wanted - self.previous

    def plan_at(self, s: float) -> SwingPlan:
        """The plan the step would take for the landing at fraction ``s`` (built independently of
        the search: the same cubics as the generator's)."""
        target = self.previous + s * self.delta
        step = self.step
        if self.t_now <= step.ts:
            return SwingPlan.pre_swing(step.ts, step.te, pose_vector(step.swing_start), target)
        return step.plan.replanned(self.t_now, target)


def random_case(rng: np.random.Generator, support_yaw: float | None = None, aligned: bool = False) -> Case:
    """A step in the support frame of a random support pose, made feasible by the reference, in
    two cases out of three replanned once in its swing (so that it moves when changed again), and
    a wanted landing: random, or (``aligned``) moved from the current one by a multiple of the
    resolution in a random subset of the components, so that the reference retreats along the
    segment."""
    yaw = rng.uniform(-math.pi, math.pi) if support_yaw is None else support_yaw
    support = Pose2D(float(rng.uniform(-2, 2)), float(rng.uniform(-2, 2)), yaw)
    side = Side.LEFT if rng.uniform() < 0.5 else Side.RIGHT
    sign = side.sign

    def around(dx: tuple[float, float], de: tuple[float, float], dyaw: tuple[float, float]) -> Pose2D:
        return support.compose(
            float(rng.uniform(*dx)), sign * (0.19 + float(rng.uniform(*de))), sign * float(rng.uniform(*dyaw))
        )

    single = float(rng.uniform(0.15, 0.8))
    start = around((-0.3, 0.1), (-0.05, 0.05), (-0.2, 0.2))
    step = Step.design(
        side, 0.0, 0.05, single, 0.05, support, start, around((-0.2, 0.4), (-0.1, 0.1), (-0.3, 0.5)), 0.1, 0.9
    )
    step, _ = old_limit_design(step, RESOLUTION)
    if rng.uniform() < 2 / 3:
        t1 = float(rng.uniform(step.ts, step.te - 0.01))
        first = pose_vector(around((-0.2, 0.4), (-0.1, 0.1), (-0.3, 0.5)))
        step, _ = old_with_target(step, first, t1, RESOLUTION)
        t_now = float(rng.uniform(t1, step.te - 0.005))
    else:
        t_now = float(rng.uniform(0.0, step.te - 0.005))
    previous = pose_vector(step.target)
    if aligned:
        mask = np.zeros(3, dtype=bool)
        while not mask.any():
            mask = rng.uniform(size=3) < 0.5
        caps = np.array([0.4, 0.3, 0.6])
        t = float(rng.uniform(0.0, np.min(caps[mask] / RESOLUTION[mask])))
        wanted = previous + t * RESOLUTION * np.where(rng.uniform(size=3) < 0.5, -1.0, 1.0) * mask
    else:
        wanted = pose_vector(around((-0.3, 0.5), (-0.15, 0.15), (-0.4, 0.6)))
        wanted[2] = start.yaw + (wanted[2] - start.yaw + math.pi) % (2 * math.pi) - math.pi
    return Case(step, t_now, wanted)


def search(case: Case, method: str):
    pose = Pose2D(*map(float, case.wanted))
    return case.step.retarget(pose, case.t_now, LIMITS, RESOLUTION, search=method)


# -- the closed form ----------------------------------------------------------------------------------


def test_mean_velocity_bounds_match_densely_sampled_cubics() -> None:
    """lo and hi are where a cubic from (0, v0) to (w D, 0) starts to break a limit."""
    rng = np.random.default_rng(3)
    u = np.linspace(0.0, 1.0, 20001)
    for _ in range(300):
        V, A = rng.uniform(0.2, 2.0), rng.uniform(2.0, 40.0)
        limits = SwingLimits(np.array([V]), np.array([A]))
        v0 = rng.uniform(-V, V) if rng.uniform() < 0.9 else rng.choice([-V, 0.0, V])
        D = rng.uniform(0.005, 0.8)
        lo, hi = mean_velocity_bounds(np.array([v0]), D, limits)
        if v0 == 0.0:
            assert lo[0] < 0.0 < hi[0]  # from rest, staying put is always feasible

        def breaks(w: float, v0: float = v0, D: float = D, V: float = V, A: float = A) -> bool:
            c = hermite_cubic(0.0, D, np.array([0.0]), np.array([v0]), np.array([w * D]))
            t = u * D
            v = np.abs(evaluate_cubic(c, t, 1)).max()
            a = np.abs(evaluate_cubic(c, t, 2)).max()
            return bool(v > V * (1 + 1e-7) or a > A * (1 + 1e-7))

        margin = 1e-4 * (V + A * D)
        if lo[0] <= hi[0]:
            assert not breaks(hi[0] - margin) or hi[0] - margin < lo[0]
            assert not breaks(lo[0] + margin) or lo[0] + margin > hi[0]
            assert not breaks(0.5 * (lo[0] + hi[0]))
        assert breaks(hi[0] + margin)
        assert breaks(lo[0] - margin)


def test_bounds_of_a_broken_start_velocity_are_empty() -> None:
    lo, hi = mean_velocity_bounds(np.array([2.0, 0.0, -4.0]), 0.3, LIMITS)
    assert lo[0] > hi[0] and lo[1] <= hi[1] and lo[2] > hi[2]


# -- against the reference and the dense check ----------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
def test_along_the_segment_the_search_is_at_least_as_far_as_the_fixed_step_retreat(method) -> None:
    """Wanted landings moved by multiples of the resolution (the reference retreats along the
    segment): the landing found is feasible and at least as far along the segment as the
    reference's, less one resolution (closed form: not less at all)."""
    rng = np.random.default_rng(11 if method == "closed-form" else 12)
    limited = 0
    for _ in range(150):
        case = random_case(rng, aligned=True)
        result = search(case, method)
        old, _ = old_with_target(case.step, case.wanted, case.t_now, RESOLUTION)
        delta = case.delta
        # the reference's landing is on the segment: its fraction is the same in every component
        moving = np.abs(delta) > 0
        fractions = ((pose_vector(old.target) - case.previous)[moving]) / delta[moving]
        s_old = float(fractions.mean())
        np.testing.assert_allclose(fractions, s_old, atol=1e-9)
        slack = 1e-9 if method == "closed-form" else fraction_resolution(delta)
        assert result.fraction >= s_old - slack
        np.testing.assert_allclose(
            pose_vector(result.step.target), case.previous + result.fraction * delta, atol=1e-12
        )
        assert densely_within_limits(result.step.plan, case.step.support.yaw)
        limited += result.limited
    assert limited > 30  # the cases do exercise the limits


@pytest.mark.parametrize("method", METHODS)
def test_with_an_unturned_support_the_search_reaches_past_the_box_of_the_fixed_step_retreat(method) -> None:
    """Any wanted landing, support foot along the world axes: the limits are then a box in world
    x, y, yaw, so the segment point in the box between the previous landing and the reference's is
    feasible, and the search reaches at least as far (less one resolution for the bisection)."""
    rng = np.random.default_rng(21 if method == "closed-form" else 22)
    for k in range(120):
        case = random_case(rng, support_yaw=(0.0, 0.5 * math.pi, math.pi, -0.5 * math.pi)[k % 4])
        result = search(case, method)
        old, _ = old_with_target(case.step, case.wanted, case.t_now, RESOLUTION)
        s_old = box_fraction(pose_vector(old.target), case.previous, case.delta)
        assert densely_within_limits(case.plan_at(s_old), case.step.support.yaw)
        slack = 1e-9 if method == "closed-form" else fraction_resolution(case.delta)
        assert result.fraction >= s_old - slack
        assert densely_within_limits(result.step.plan, case.step.support.yaw)


@pytest.mark.parametrize("method", METHODS)
def test_the_landing_is_feasible_and_within_a_resolution_of_the_farthest_feasible_point(method) -> None:
    """Any support yaw, any wanted landing: the landing is on the segment and feasible, and no
    point of the segment beyond it by more than one resolution (closed form: by more than 1e-6 of
    the segment) is feasible (checked on a grid of a quarter resolution)."""
    rng = np.random.default_rng(31 if method == "closed-form" else 32)
    for _ in range(100):
        case = random_case(rng)
        result = search(case, method)
        s, yaw = result.fraction, case.step.support.yaw
        np.testing.assert_allclose(
            pose_vector(result.step.target), case.previous + s * case.delta, atol=1e-12
        )
        assert densely_within_limits(result.step.plan, yaw)
        assert result.limited == (s < 1.0)
        if s >= 1.0:
            continue
        step = fraction_resolution(case.delta)
        first = s + (1e-6 if method == "closed-form" else step)
        for s_beyond in np.arange(first, 1.0 + 1e-12, 0.25 * step):
            assert not within_limits(case.plan_at(float(s_beyond)).cubic, yaw, LIMITS)
        assert not within_limits(case.plan_at(min(first, 1.0)).cubic, yaw, LIMITS)


@pytest.mark.parametrize("method", METHODS)
def test_designed_steps_are_drawn_back_at_least_as_little_as_by_the_fixed_step_retreat(method) -> None:
    rng = np.random.default_rng(41 if method == "closed-form" else 42)
    moved = 0
    for _ in range(150):
        support = Pose2D(float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1)), 0.0)
        start = support.compose(float(rng.uniform(-0.4, 0.1)), 0.19 + float(rng.uniform(-0.1, 0.1)))
        landing = support.compose(
            float(rng.uniform(-0.3, 0.6)), 0.19 + float(rng.uniform(-0.2, 0.2)), float(rng.uniform(-0.6, 0.6))
        )
        step = Step.design(
            Side.LEFT, 0.0, 0.05, float(rng.uniform(0.1, 0.8)), 0.05, support, start, landing, 0.1, 0.9
        )
        result = search_design(step, LIMITS, RESOLUTION, method)
        old, _ = old_limit_design(step, RESOLUTION)
        origin, delta = pose_vector(start), pose_vector(step.target) - pose_vector(start)
        s_old = box_fraction(pose_vector(old.target), origin, delta)
        slack = 1e-9 if method == "closed-form" else fraction_resolution(delta)
        assert result.fraction >= s_old - slack
        np.testing.assert_allclose(
            pose_vector(result.step.target), origin + result.fraction * delta, atol=1e-12
        )
        assert densely_within_limits(result.step.plan, 0.0)
        assert result.limited == (result.fraction < 1.0)
        if not result.limited:
            assert result.step is step
        moved += result.limited
    assert moved > 30


# -- cost ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
def test_limit_evaluations_are_logarithmic_in_the_distance(method) -> None:
    """Bisection: one check of the wanted landing, then one per halving down to the resolution,
    1 + ceil(log2(distance / resolution)); the closed form: one check (none when no move is
    possible), as long as the check confirms it. The reference needs one per resolution."""
    rng = np.random.default_rng(51 if method == "closed-form" else 52)
    total, total_old = 0, 0
    for k in range(150):
        case = random_case(rng, aligned=k % 2 == 0)
        result = search(case, method)
        _, checks_old = old_with_target(case.step, case.wanted, case.t_now, RESOLUTION)
        steps = float(np.max(np.abs(case.delta) / RESOLUTION))  # distance in resolutions
        bound = 1 + math.ceil(math.log2(max(steps, 1.0)))
        if method == "closed-form":
            assert result.evaluations <= 1
        else:
            assert result.evaluations <= bound
        total, total_old = total + result.evaluations, total_old + checks_old
    assert total * 3 < total_old


@pytest.mark.parametrize("boundary", [0.0, 1e-3, 0.3, 0.5, 0.77, 1.0 - 1e-3])
@pytest.mark.parametrize("resolution", [0.5, 0.1, 1e-3, 1e-6])
def test_bisection_stops_within_its_resolution_of_the_boundary(boundary, resolution) -> None:
    calls: list[float] = []

    def feasible(s: float) -> bool:
        calls.append(s)
        return s <= boundary

    s, evaluations = bisect_fraction(feasible, resolution)
    assert evaluations == len(calls) == 1 + math.ceil(math.log2(1.0 / resolution) - 1e-12)
    assert s <= boundary < s + resolution and calls[0] == 1.0


def test_unchanged_and_feasible_landings_cost_at_most_one_evaluation() -> None:
    rng = np.random.default_rng(61)
    for _ in range(50):
        case = random_case(rng)
        same = case.step.retarget(case.step.target, case.t_now, LIMITS, RESOLUTION)
        assert same.step is case.step and not same.limited and same.evaluations == 0
        near = case.previous + 1e-4 * np.array([1.0, -1.0, 1.0])
        result = case.step.retarget(Pose2D(*map(float, near)), case.t_now, LIMITS, RESOLUTION)
        assert result.evaluations <= 1
        if not result.limited:
            np.testing.assert_allclose(pose_vector(result.step.target), near, atol=1e-12)


def test_the_generator_entry_points_agree_with_the_search() -> None:
    """with_target and limit_design keep their signatures and return the search's step and flag."""
    from shortcycle.footsteps.step import limit_design

    rng = np.random.default_rng(71)
    for _ in range(20):
        case = random_case(rng)
        pose = Pose2D(*map(float, case.wanted))
        step, limited = case.step.with_target(pose, case.t_now, LIMITS, RESOLUTION)
        result = case.step.retarget(pose, case.t_now, LIMITS, RESOLUTION)
        assert step.target == result.step.target and limited == result.limited
        np.testing.assert_array_equal(step.plan.cubic.c, result.step.plan.cubic.c)
        designed, moved = limit_design(case.step, LIMITS, RESOLUTION)
        found = search_design(case.step, LIMITS, RESOLUTION)
        assert designed.target == found.step.target and moved == found.limited
