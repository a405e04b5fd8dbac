"""Landing region, free-leg limits under replanning, foot placement adjustment (Figs. 9, 10)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, seed, settings
from hypothesis import strategies as st

from helpers import forward_command, zmp_from_csv
from shortcycle.exceptions import CommandError
from shortcycle.experiments.sudden_change import CHANGE_TIME, write_sudden_change
from shortcycle.footsteps.commands import FootstepCommand
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.footsteps.landing_region import clamp_landing, is_inside
from shortcycle.footsteps.step import Step, pose_vector
from shortcycle.generation.generator import PatternGenerator
from shortcycle.generation.pattern import read_csv
from shortcycle.parameters import LandingParameters
from shortcycle.robot.model import RobotModel
from shortcycle.swing.limits import SwingLimits, peaks_in_support_frame

REGION = LandingParameters()
SPACING = 0.19
LIMITS = SwingLimits.of(REGION.max_velocity, REGION.max_acceleration)

poses = st.builds(Pose2D, st.floats(-3, 3), st.floats(-3, 3), st.floats(-4, 4))


@seed(4)
@settings(max_examples=300, deadline=None)
@given(landing=poses, support=poses, side=st.sampled_from(Side))
def test_clamped_landing_is_inside_and_clamping_is_idempotent(landing, support, side) -> None:
    clamp = clamp_landing(landing, support, side, REGION, SPACING)
    assert is_inside(clamp.pose, support, side, REGION, SPACING, tol=1e-7)
    again = clamp_landing(clamp.pose, support, side, REGION, SPACING)
    assert not again.clamped
    if is_inside(landing, support, side, REGION, SPACING, tol=-1e-7):
        assert not clamp.clamped
        assert math.hypot(clamp.pose.x - landing.x, clamp.pose.y - landing.y) < 1e-9
    else:
        assert clamp.clamped and "outside the landing region" in clamp.message


def in_region(dx, e, theta, tol: float = 1e-9):
    """The region as LandingParameters defines it, in the support frame (dx forward, e lateral
    outwards, θ relative yaw outwards), written out from its docstring."""
    r = REGION
    return (
        (dx**2 + (e - SPACING) ** 2 <= r.radius**2 + tol)
        & (np.abs(e - SPACING) <= r.band / 2 + tol)
        & (e >= r.min_distance + r.min_distance_per_yaw * np.abs(theta) - tol)
        & (-r.max_yaw_in - tol <= theta)
        & (theta <= r.max_yaw_out + tol)
    )


def support_coordinates(pose: Pose2D, support: Pose2D, side: Side) -> tuple[float, float, float]:
    """(dx, e, θ) of a pose in the frame of the support sole, lateral and yaw outwards."""
    c, s = math.cos(support.yaw), math.sin(support.yaw)
    ex, ey = pose.x - support.x, pose.y - support.y
    dyaw = math.remainder(pose.yaw - support.yaw, 2 * math.pi)
    return c * ex + s * ey, side.sign * (-s * ex + c * ey), side.sign * dyaw


GRID_STEP = 0.001
_DX, _E = np.meshgrid(
    np.arange(-REGION.radius, REGION.radius + GRID_STEP / 2, GRID_STEP),
    np.arange(SPACING - REGION.radius, SPACING + REGION.radius + GRID_STEP / 2, GRID_STEP),
)
YAW_GRID = np.linspace(-math.pi, math.pi, 62832)


@seed(7)
@settings(max_examples=200, deadline=None)
@given(
    support=poses,
    side=st.sampled_from(Side),
    offset=st.tuples(st.floats(-0.6, 0.6), st.floats(-0.3, 0.7), st.floats(-1.2, 1.2)),
)
def test_clamped_landing_is_the_nearest_point_of_the_region(support, side, offset) -> None:
    """Against a brute-force search: the yaw is the allowed relative yaw nearest the landing's
    (on a grid of 1e-4 rad), and no point of a 1 mm grid of the region at that yaw is nearer in
    position than the clamped landing (and the grid comes within two steps of it)."""
    dx, e, theta = offset
    landing = support.compose(dx, side.sign * e, side.sign * theta)
    clamp = clamp_landing(landing, support, side, REGION, SPACING)
    dx_c, e_c, theta_c = support_coordinates(clamp.pose, support, side)
    allowed = YAW_GRID[in_region(0.0, SPACING, YAW_GRID)]  # the neutral position is in at every allowed yaw
    assert abs(theta_c - allowed[np.argmin(np.abs(allowed - theta))]) <= 1e-4
    assert in_region(dx_c, e_c, theta_c, tol=1e-9)
    grid = in_region(_DX, _E, theta_c)
    nearest = np.sqrt((_DX[grid] - dx) ** 2 + (_E[grid] - e) ** 2).min()
    distance = math.hypot(dx_c - dx, e_c - e)
    assert distance <= nearest + 1e-9
    assert distance >= nearest - 2 * GRID_STEP
    assert clamp.clamped == (distance > 1e-9 or abs(theta_c - theta) > 1e-9)


def a_step(side: Side = Side.LEFT) -> Step:
    support = Pose2D(0.0, -side.sign * SPACING / 2)
    start = Pose2D(-0.1, side.sign * SPACING / 2)
    return Step.design(
        side, 0.0, 0.05, 0.7, 0.05, support, start, Pose2D(0.1, side.sign * SPACING / 2), 0.1, 0.9
    )


@seed(5)
@settings(max_examples=150, deadline=None)
@given(
    changes=st.lists(
        st.tuples(st.floats(0.0, 0.75), st.floats(-0.4, 0.4), st.floats(-0.1, 0.1), st.floats(-0.3, 0.3)),
        min_size=1,
        max_size=6,
    )
)
def test_replans_are_continuous_and_within_limits(changes) -> None:
    step = a_step()
    for t_now, dx, dy, dyaw in sorted(changes):
        old = step
        wanted = Pose2D(step.support.x + dx, step.support.y + SPACING + dy, dyaw)
        step, limited = step.with_target(wanted, t_now, LIMITS, np.array(REGION.retreat_step))
        t = np.array([t_now])
        # position and velocity continuous across the replan
        np.testing.assert_allclose(step.plan.position(t), old.plan.position(t), atol=1e-9)
        np.testing.assert_allclose(step.plan.velocity(t), old.plan.velocity(t), atol=1e-7)
        # the active cubic respects the limits
        if step is not old:
            v, a = peaks_in_support_frame(step.plan.cubic, step.support.yaw)
            assert np.all(v <= LIMITS.velocity + 1e-9) and np.all(a <= LIMITS.acceleration + 1e-9)
        # without the limits stopping it, the wanted target is taken; otherwise the target lies
        # between the previous feasible one and the wanted one
        if t_now < old.te:
            if not limited:
                np.testing.assert_allclose(pose_vector(step.target), pose_vector(wanted), atol=1e-9)
            else:
                new, prev, want = pose_vector(step.target), pose_vector(old.target), pose_vector(wanted)
                lo, hi = np.minimum(prev, want) - 1e-9, np.maximum(prev, want) + 1e-9
                assert np.all((lo <= new) & (new <= hi))
        else:
            assert step is old  # after te the landing is fixed


def test_impossible_landings_are_clamped_or_refused_and_the_walk_goes_on(table) -> None:
    gen = PatternGenerator(table=table)
    seen: dict[tuple[float, Side], Step] = {}  # every step's landing as planned at each cycle

    def run(cycles: int):
        segment = None
        for _ in range(cycles):
            segment = gen.cycle()
            assert segment.is_finite()
            for item in gen.committed:
                if isinstance(item, Step):
                    check_inside(item)
                    seen[(round(item.t_begin, 6), item.swing_side)] = item
        return segment

    def check_inside(step: Step) -> None:
        assert in_region(*support_coordinates(step.target, step.support, step.swing_side), tol=1e-7), step

    gen.submit(forward_command(8))
    run(150)
    steps = [i for i in gen.committed if isinstance(i, Step)]
    step = steps[-1]
    support = step.support
    through = Footstep(step.swing_side, support.compose(0.0, -step.swing_side.sign * 0.1), 0.8, 0.1)
    far = Footstep(step.swing_side, support.compose(2.0, 0.0), 0.8, 0.1)
    gen.submit(FootstepCommand((through, *gen.upper.pending)))
    run(5)
    gen.submit(FootstepCommand((far, *gen.upper.pending)))
    with pytest.raises(CommandError, match="finite"):
        gen.submit(FootstepCommand((Footstep(step.swing_side, Pose2D(math.nan, 0.0), 0.8, 0.1),)))
    segment = run(300)
    kinds = [e.kind for e in gen.events]
    assert "clamped" in kinds and "refused" in kinds
    messages = " ".join(e.message for e in gen.events if e.kind == "clamped")
    assert "outside the landing region" in messages
    # every step planned (at every cycle, so also every step taken) landed inside the region of
    # its support foot (checked in run), and the walk went on past the far landing's region
    assert len(seen) >= 8
    feet_x = segment.feet[-1, :, 0]
    assert np.all(np.isfinite(feet_x)) and feet_x.max() > 0.8


@pytest.fixture(scope="module")
def sudden(tmp_path_factory):
    out = tmp_path_factory.mktemp("sudden")
    with_adjust = write_sudden_change(out / "adjust", adjust=True)
    without = write_sudden_change(out / "plain", adjust=False)
    return out, with_adjust, without


def _zmp_error_after_change(path, robot) -> np.ndarray:
    columns = read_csv(path)
    zmp = zmp_from_csv(path, robot)
    after = (columns["t"] > CHANGE_TIME) & np.isfinite(zmp[:, 0])
    return np.abs(zmp[after, 0] - columns["zmp_ref_x"][after])


@pytest.mark.slow
def test_sudden_change_zmp_error_stays_within_tolerance_only_with_adjustment(sudden) -> None:
    out, with_adjust, without = sudden
    robot = RobotModel()
    adjusted = _zmp_error_after_change(out / "adjust" / "pattern.csv", robot)
    plain = _zmp_error_after_change(out / "plain" / "pattern.csv", robot)
    assert adjusted.max() <= 0.021
    assert plain.max() > 0.03
    assert with_adjust["adjustments"] >= 1 and without["adjustments"] == 0
    for name in ("landing_cmd_x", "landing_adj_x"):
        assert name in read_csv(out / "adjust" / "pattern.csv")
    assert (out / "adjust" / "sudden_change.png").stat().st_size > 10_000


def _support_frame_derivatives(columns, swing: str, support: str, T: float = 0.01):
    """Velocity and acceleration of the swing sole in the support sole's frame, by central
    differences, at the samples where the swing foot is in the air and its neighbours too."""
    xy = np.column_stack([columns[f"{swing}_x"], columns[f"{swing}_y"]])
    yaw = np.unwrap(columns[f"{swing}_yaw"])
    air = columns[f"{swing}_z"] > 0.0
    support_yaw = columns[f"{support}_yaw"]
    velocities, accelerations = [], []
    for k in range(1, len(yaw) - 1):
        if not (air[k - 1] or air[k] or air[k + 1]):
            continue
        c, s = math.cos(support_yaw[k]), math.sin(support_yaw[k])
        R = np.array([[c, s], [-s, c]])
        v = R @ (xy[k + 1] - xy[k - 1]) / (2 * T)
        a = R @ (xy[k + 1] - 2 * xy[k] + xy[k - 1]) / T**2
        velocities.append([*np.abs(v), abs(yaw[k + 1] - yaw[k - 1]) / (2 * T)])
        accelerations.append([*np.abs(a), abs(yaw[k + 1] - 2 * yaw[k] + yaw[k - 1]) / T**2])
    return np.array(velocities), np.array(accelerations)


@pytest.mark.slow
@pytest.mark.parametrize("run", ["adjust", "plain"])
def test_free_foot_respects_velocity_and_acceleration_limits(sudden, run) -> None:
    out, _, _ = sudden
    columns = read_csv(out / run / "pattern.csv")
    for swing, support in (("lfoot", "rfoot"), ("rfoot", "lfoot")):
        v, a = _support_frame_derivatives(columns, swing, support)
        assert np.all(v.max(axis=0) <= LIMITS.velocity + 1e-6)
        assert np.all(a.max(axis=0) <= LIMITS.acceleration + 1e-6)


@pytest.mark.parametrize("offset", [0.005, 0.03])
def test_a_new_command_inside_the_region_lands_where_it_asks_after_one_beyond_it(offset) -> None:
    """The anti-windup keeps ``landing - commanded`` as a step's adjustment when the region
    clamps it: for a command beyond the region that includes the command's own overshoot,
    which a later command inside the region then took as an adjustment. Commanded 0.35 m
    ahead (the region reaches 0.25 m), then 0.10 m: the foot went to 0.0 m. The adjustment
    could not act beyond the edge (it was held there), so the new command lands as asked."""
    from shortcycle.footsteps.landing_book import LandingBook
    from shortcycle.footsteps.landings import LandingRules, retarget
    from shortcycle.parameters import Parameters

    rules = LandingRules.of(Parameters())
    support, start = Pose2D(0.0, 0.0, 0.0), Pose2D(0.0, -0.19, 0.0)
    step = Step.design(Side.RIGHT, 0.0, 0.05, 0.7, 0.05, support, start, start, 0.1, 0.9)
    key = rules.key(step.t_begin)
    book = LandingBook().with_commanded(key, Pose2D(0.2, -0.19, 0.0)).with_offset(key, (offset, 0.0))
    said: list[str] = []
    edge = clamp_landing(Pose2D(1.0, -0.19, 0.0), support, Side.RIGHT, LandingParameters(), 0.19).pose.x
    for t, asked, expected in ((0.10, 0.35, edge), (0.12, 0.10, 0.10)):
        step, book = retarget(rules, book, step, Pose2D(asked, -0.19, 0.0), t, lambda k, m: said.append(m))
        assert step.target.x == pytest.approx(expected, abs=1e-12), (asked, step.target)
    assert edge == pytest.approx(0.25, abs=1e-3) and said  # the region's edge, the clamp reported


def test_a_landing_the_limits_leave_outside_the_region_says_so() -> None:
    """Drawn back along the segment from a swing start outside the new support's region (the
    support foot turned out by 0.5 rad, a 0.25 s step), the landing can be left outside the
    region, 6 cm too close to the support foot: reported as drawn back only, before."""
    from shortcycle.footsteps.landing_region import is_inside
    from shortcycle.footsteps.landings import LandingRules, plan_footstep
    from shortcycle.parameters import Parameters

    p = Parameters()
    rules, spacing = LandingRules.of(p), p.gait.foot_spacing
    left, right = Pose2D(0.15, spacing, 0.5), Pose2D(0.0, 0.0, 0.0)
    assert not is_inside(right, left, Side.RIGHT, p.landing, spacing)  # the swing start
    footstep = Footstep(Side.RIGHT, left.compose(0.1, -spacing, 0.0), 0.25, 0.04)
    planned = plan_footstep(rules, footstep, 0.0, {Side.LEFT: left, Side.RIGHT: right}, True, None, p.gait)
    assert not is_inside(planned.step.target, left, Side.RIGHT, p.landing, spacing)
    assert planned.note is not None and "outside the landing region" in planned.note
    inside = Footstep(Side.RIGHT, left.compose(0.0, -spacing, 0.0), 0.8, 0.1)  # slow: within both
    calm = plan_footstep(
        rules, inside, 0.0, {Side.LEFT: left, Side.RIGHT: left.compose(0, -spacing, 0)}, True, None, p.gait
    )
    assert calm.note is None or "outside" not in calm.note


def test_a_step_designed_ahead_keeps_landing_where_a_new_command_inside_the_region_asks() -> None:
    """The same for a step not yet begun: its adjustment re-based for the new command was
    used in that cycle's design only, the book kept the old one, and from the next cycle on
    the step went back to the new command less the first one's overshoot (0.20 m for 0.30)."""
    from dataclasses import replace

    from shortcycle.generation.design import design
    from shortcycle.parameters import GaitParameters

    g = GaitParameters()

    def command(x: float) -> FootstepCommand:  # a left step of 0.2 m, then the right one to x
        return FootstepCommand(
            (
                Footstep(Side.LEFT, Pose2D(0.2, 0.095), g.step_duration, g.double_support_duration),
                Footstep(Side.RIGHT, Pose2D(x, -0.095), g.step_duration, g.double_support_duration),
            )
        )

    def right_ahead(gen: PatternGenerator) -> Step | None:
        items = design(gen.setup, gen.state).references.items
        return next((i for i in items if isinstance(i, Step) and i.swing_side is Side.RIGHT), None)

    gen = PatternGenerator(whole_body=False)
    gen.submit(command(0.55))  # beyond the region, which reaches 0.45 m there
    gen.cycle()
    while (step := right_ahead(gen)) is None:  # designed once within the preview
        gen.cycle()
    key = gen.setup.key(step.t_begin)
    assert step.target.x == pytest.approx(0.45, abs=1e-9)
    gen.state = replace(gen.state, book=gen.state.book.with_offset(key, (0.0, 0.0)))  # as a try leaves it
    gen.cycle()
    gen.submit(command(0.30))
    for _ in range(3):
        gen.cycle()
        ahead = right_ahead(gen)
        assert ahead is not None and ahead.target.x == pytest.approx(0.30, abs=1e-9)
