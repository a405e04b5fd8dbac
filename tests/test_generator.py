"""The 20 ms cycle: tracking on the forward walk, continuity, online landing changes,
and bad commands mid-walk."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from helpers import forward_command
from shortcycle.exceptions import CommandError
from shortcycle.footsteps.commands import FootstepCommand, PostureCommand, StopCommand, VelocityCommand
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.footsteps.step import Step
from shortcycle.generation.generator import PatternGenerator
from shortcycle.generation.pattern import Pattern
from shortcycle.parameters import LandingParameters, Parameters
from shortcycle.planning import run_plan
from shortcycle.scenario_library import builtin_scenarios


@pytest.fixture(scope="module")
def forward_run(table):
    scenario = builtin_scenarios()["forward"]
    return run_plan(scenario, generator=PatternGenerator(table=table, whole_body=False))


def test_forward_cart_table_zmp_follows_reference_within_10_mm(forward_run) -> None:
    """The cart-table pattern alone (no whole-body model)."""
    pattern = forward_run.pattern
    error = pattern.stack("zmp_cart") - pattern.stack("zmp_ref")
    assert np.abs(error).max(axis=0).max() <= 0.010  # per axis, every sample
    # and the walk really happened: 2 m forward, 11 single supports
    com = pattern.stack("com")
    assert com[-1, 0] == pytest.approx(2.0, abs=0.01)
    assert com[-1, 1] == pytest.approx(0.0, abs=0.01)


def test_cart_table_zmp_is_com_minus_scaled_acceleration(forward_run) -> None:
    """eq. (1), recomputed from the CoM positions by central differences.

    For a CoM with piecewise-constant jerk u, the second difference is exactly
    q̈(k) + (u(k) - u(k-1)) T / 6."""
    pattern = forward_run.pattern
    com = pattern.stack("com")
    jerk = pattern.stack("jerk")
    dt = 0.01
    second = (com[2:, :2] - 2.0 * com[1:-1, :2] + com[:-2, :2]) / dt**2
    acc = second - (jerk[1:-1] - jerk[:-2]) * dt / 6.0
    zmp = com[1:-1, :2] - com[1:-1, 2:3] / 9.81 * acc
    np.testing.assert_allclose(zmp, pattern.stack("zmp_cart")[1:-1], atol=1e-8)


def test_segments_connect_continuously(forward_run) -> None:
    pattern = forward_run.pattern
    t = pattern.stack("t")
    np.testing.assert_allclose(np.diff(t), 0.01, atol=1e-9)
    com = pattern.stack("com")
    vel = pattern.stack("com_velocity")
    acc = pattern.stack("com_acceleration")
    jerk = pattern.stack("jerk")
    dt = 0.01
    predicted = com[:-1, :2] + vel[:-1, :2] * dt + acc[:-1, :2] * dt**2 / 2 + jerk[:-1] * dt**3 / 6
    np.testing.assert_allclose(predicted, com[1:, :2], atol=1e-12)
    feet = pattern.stack("feet")
    assert np.abs(np.diff(feet[:, :, :3], axis=0)).max() < 0.02  # no jumps: < 2 m/s over 10 ms
    assert feet[:, :, 2].min() >= -1e-12


def _walk_until(gen: PatternGenerator, predicate, limit: int = 2000) -> None:
    for _ in range(limit):
        if predicate(gen):
            return
        gen.cycle()
    raise AssertionError("condition never met")


def _current_step(gen: PatternGenerator) -> Step | None:
    steps = [i for i in gen.committed if isinstance(i, Step)]
    return steps[-1] if steps else None


def test_landing_change_at_any_cycle_shows_in_the_very_next_segment(table) -> None:
    """With the free-leg limits out of the way (they may hold a late change back)."""
    unlimited = LandingParameters(
        max_velocity=(1e3, 1e3, 1e3), max_acceleration=(1e5, 1e5, 1e5), adjust=False
    )
    gen = PatternGenerator(Parameters(landing=unlimited), table=table)
    gen.submit(forward_command(6))
    _walk_until(gen, lambda g: (s := _current_step(g)) is not None and s.t_begin > 2.0)
    step = _current_step(gen)
    checked = 0
    while gen.t < step.t_end - 1e-9:
        twin = gen.fork()
        target = step.target.compose(0.03, 0.0, 0.05)  # inside the landing region
        command = FootstepCommand((Footstep(step.swing_side, target, 0.8, 0.1), *twin.upper.pending))
        twin.submit(command)
        changed = twin.cycle()
        same = gen.cycle()
        difference = max(np.abs(changed.com - same.com).max(), np.abs(changed.feet - same.feet).max())
        if changed.t[0] < step.te:
            assert difference > 1e-8, f"no effect at t = {changed.t[0]:.2f} s"  # float noise is ~1e-15
            moved = _current_step(twin)
            assert moved.target.x == pytest.approx(target.x)
            landing = twin.last_references.zmp_ref[round((step.t_end - changed.t[0]) / 0.01)]
            assert landing[0] == pytest.approx(0.5 * (step.support.x + moved.target.x), abs=1e-9)
        else:
            assert difference == 0.0  # after te the landing is fixed
            assert twin.events[-1].kind == "late-landing-change"
        checked += 1
    assert checked == round((step.t_end - step.t_begin) / 0.02)


def test_replanned_swing_is_continuous_in_position_and_velocity(table) -> None:
    gen = PatternGenerator(table=table)
    gen.submit(forward_command(6))
    _walk_until(
        gen,
        lambda g: (
            (s := _current_step(g)) is not None and s.t_begin > 2.0 and s.ts < g.t < 0.5 * (s.ts + s.te)
        ),
    )
    step = _current_step(gen)
    side = 0 if step.swing_side is Side.LEFT else 1
    before = [gen.cycle() for _ in range(3)]
    gen.submit(FootstepCommand((Footstep(step.swing_side, step.target.compose(-0.06, 0.02), 0.8, 0.1),)))
    after = [gen.cycle() for _ in range(3)]
    feet = np.concatenate([s.feet[:, side] for s in before + after])
    vel = np.concatenate([s.feet_velocity[:, side] for s in before + after])
    # velocity is continuous: the replanned cubic starts with the current velocity
    jump = np.abs(np.diff(vel[:, :2], axis=0)).max()
    acc_bound = 60.0 * 0.01  # a generous acceleration bound for this small change [m/s² * s]
    assert jump < acc_bound
    # position continuity: finite differences agree with the velocity
    fd = np.diff(feet[:, :2], axis=0) / 0.01
    mid = 0.5 * (vel[1:, :2] + vel[:-1, :2])
    np.testing.assert_allclose(fd, mid, atol=0.05)


def test_bad_commands_mid_walk_are_refused_and_the_walk_goes_on(table) -> None:
    gen = PatternGenerator(table=table)
    gen.submit(forward_command(6))
    reference = PatternGenerator(table=table)
    reference.submit(forward_command(6))
    bad = [
        FootstepCommand((Footstep(Side.LEFT, Pose2D(float("nan"), 0.1), 0.8, 0.1),)),
        FootstepCommand((Footstep(Side.LEFT, Pose2D(0.1, 0.1), -0.8, 0.1),)),
        FootstepCommand((Footstep(Side.LEFT, Pose2D(0.1, 0.1, math.inf), 0.8, 0.1),)),
        FootstepCommand((Footstep(Side.LEFT, Pose2D(0.1, 0.1), 0.8, 0.9),)),
        VelocityCommand(vx=float("inf")),
        VelocityCommand(vx="fast"),  # type: ignore[arg-type]
        PostureCommand(joints={"NO_SUCH_JOINT": 0.1}),
        PostureCommand(joints={"WAIST_P": 5.0}),
        PostureCommand(torso_pitch=float("nan")),
        "walk faster",
    ]
    a, b = Pattern(), Pattern()
    for k in range(300):
        if k % 20 == 5 and k // 20 < len(bad):
            with pytest.raises(CommandError):
                gen.submit(bad[k // 20])
        a.append(gen.cycle())
        b.append(reference.cycle())
    np.testing.assert_array_equal(a.stack("com"), b.stack("com"))
    assert len([e for e in gen.events if e.kind == "refused"]) == len(bad)
    assert a.stack("com")[-1, 0] > 0.5


def test_stop_command_closes_the_feet_and_stands(table) -> None:
    gen = PatternGenerator(table=table)
    gen.submit(VelocityCommand(0.2))
    for _ in range(200):
        gen.cycle()
    gen.submit(StopCommand())
    segments = [gen.cycle() for _ in range(300)]
    last = segments[-1]
    assert last.phase[-1] == "STAND"
    left, right = last.feet[-1, 0], last.feet[-1, 1]
    assert abs(left[0] - right[0]) < 1e-9
    assert left[1] - right[1] == pytest.approx(0.19, abs=1e-9)
    np.testing.assert_allclose(last.com[-1, :2], 0.5 * (left[:2] + right[:2]), atol=2e-3)


def test_the_closing_step_keeps_the_timing_of_the_walk_it_ends(table) -> None:
    """Stopping from 0.25 s steps, the closing step takes 0.25 s too; with the gait's 0.8 s
    the sudden change of timing threw the plan's ZMP 197 mm off its reference after the stop
    of ``quick-side`` (47 mm now; 34 mm at most while it side-steps)."""
    from shortcycle.generation.upper_layer import UpperLayer
    from shortcycle.parameters import GaitParameters

    gait = GaitParameters()
    feet = {Side.LEFT: Pose2D(0.0, 0.3), Side.RIGHT: Pose2D(0.05, 0.0)}
    quick = UpperLayer(gait).accept(VelocityCommand(0.0, 0.3, 0.0, step_duration=0.25, double_support=0.04))
    closing = quick.accept(StopCommand()).closing_footstep(feet, Side.RIGHT)
    assert closing is not None and (closing.duration, closing.double_support) == (0.25, 0.04)
    again = quick.accept(StopCommand()).accept(StopCommand()).closing_footstep(feet, Side.RIGHT)
    assert again is not None and (again.duration, again.double_support) == (0.25, 0.04)  # a second stop
    plain = (
        UpperLayer(gait).accept(VelocityCommand(0.2)).accept(StopCommand()).closing_footstep(feet, Side.RIGHT)
    )
    assert plain is not None and (plain.duration, plain.double_support) == (
        gait.step_duration,
        gait.double_support_duration,
    )
    pattern = run_plan(
        builtin_scenarios()["quick-side"], generator=PatternGenerator(table=table)
    ).pattern.columns()
    t = np.asarray(pattern["t"])
    error = np.hypot(
        np.asarray(pattern["zmp_gen_x"]) - np.asarray(pattern["zmp_ref_x"]),
        np.asarray(pattern["zmp_gen_y"]) - np.asarray(pattern["zmp_ref_y"]),
    )
    assert error[t >= 6.0].max() < 0.1  # half of what the gait's closing step gave (197 mm)


def test_velocity_change_acts_within_one_cycle(table) -> None:
    gen = PatternGenerator(table=table)
    gen.submit(VelocityCommand(0.1))
    for _ in range(150):
        gen.cycle()
    twin = gen.fork()
    twin.submit(VelocityCommand(0.1, 0.05, 0.0))
    changed, same = twin.cycle(), gen.cycle()
    assert np.abs(changed.jerk - same.jerk).max() > 0.5  # the CoM responds at once [m/s³]
    assert np.abs(changed.com - same.com).max() > 1e-8


def test_posture_command_moves_the_upper_body_smoothly(table) -> None:
    gen = PatternGenerator(table=table)
    index = gen.robot.upper_body_joints.index("L_SHOULDER_P")
    gen.submit(PostureCommand(torso_pitch=0.2, joints={"L_SHOULDER_P": -0.5}))
    segments = [gen.cycle() for _ in range(80)]
    joint = np.concatenate([s.upper_joints[:, index] for s in segments])
    pitch = np.concatenate([s.torso_rpy[:, 1] for s in segments])
    assert joint[-1] == pytest.approx(-0.5)
    assert pitch[-1] == pytest.approx(0.2)
    assert np.abs(np.diff(joint)).max() < 0.5 * 1.5 / 1.0 * 0.01 + 1e-9  # peak rate of the cubic


def test_a_posture_command_during_a_transition_keeps_the_pattern_smooth(table) -> None:
    """Standing, a bow commanded, and halfway through its transition another pitch: the
    pattern stays as smooth as with the first command alone. (When the reference before
    the second command was the new one held still, the start state (eqs. 10-11) saw a kink
    there: 80 m/s² of CoM acceleration and 3.4 m of multibody ZMP error.)"""

    def run(second: float | None, arm: bool = False) -> tuple[float, float]:
        gen = PatternGenerator(table=table)
        gen.submit(PostureCommand(torso_pitch=0.2, joints={"L_SHOULDER_P": -0.5}))
        error = acceleration = 0.0
        for k in range(100):
            if k == 25 and second is not None:  # 0.5 s into the 1 s transition
                gen.submit(PostureCommand(torso_pitch=second))
                if arm:  # and another channel in the same cycle
                    gen.submit(PostureCommand(joints={"R_SHOULDER_P": -0.3}))
            s = gen.cycle()
            assert s.zmp_gen is not None
            error = max(error, float(np.abs(s.zmp_gen - s.zmp_ref).max()))
            acceleration = max(acceleration, float(np.abs(s.com_acceleration).max()))
        return error, acceleration

    alone = run(None)
    for again in (run(0.1), run(0.1, arm=True)):
        # within ptor (the error the foot placement adjustment tolerates), and the CoM no
        # more hurried than twice the bow alone (0.16 m/s² measured)
        assert again[0] < LandingParameters().zmp_tolerance
        assert again[1] < 2.0 * alone[1]


def test_a_retargeted_posture_is_the_old_one_before_the_command(table) -> None:
    """Before the new transition begins, the reference is the one it replaced (value and
    rate), and at its beginning the two agree."""
    from shortcycle.references.posture import PostureReference

    old = PostureReference.hold(np.zeros(3)).retarget(1.0, {0: 0.3, 2: -0.2}, 1.0)
    new = old.retarget(1.4, {0: 0.1}, 1.0)
    both = new.retarget(1.4, {2: 0.4}, 1.0)  # a second command in the same cycle
    before = np.array([0.5, 1.2, 1.399, 1.3999999])
    for order in ("value", "rate"):
        for later in (new, both):
            np.testing.assert_array_equal(getattr(later, order)(before), getattr(old, order)(before))
            at = np.array([1.4])
            np.testing.assert_allclose(getattr(later, order)(at), getattr(old, order)(at), rtol=0, atol=1e-12)
    assert np.abs(old.rate(np.array([1.4]))).max() > 0.1  # the old transition was moving there
    np.testing.assert_allclose(both.target, [0.1, 0.0, 0.4])  # both commands' targets


def test_generator_accepts_custom_initial_feet(table) -> None:
    feet = {Side.LEFT: Pose2D(1.0, 2.1, 0.5), Side.RIGHT: Pose2D(1.0, 2.1, 0.5).compose(0, -0.19)}
    gen = PatternGenerator(table=table, feet=feet)
    segment = gen.cycle()
    mid = feet[Side.LEFT].midpoint(feet[Side.RIGHT])
    np.testing.assert_allclose(segment.com[0, :2], (mid.x, mid.y))
    np.testing.assert_allclose(segment.torso_rpy[0, 2], 0.5)


def test_steps_that_end_on_a_cycle_boundary_do_not_restart_the_walk(table) -> None:
    """With 0.25 s steps every step ends on a 20 ms boundary; the next step must go on from
    the double support (half of it first), not start a walk anew (1.6 s of double support)."""
    from shortcycle.footsteps.commands import VelocityCommand
    from shortcycle.footsteps.step import Step

    gen = PatternGenerator(table=table)
    gen.submit(VelocityCommand(vx=0.2, step_duration=0.25, double_support=0.04))
    steps: dict[float, Step] = {}
    while gen.t < 4.0:
        gen.cycle()
        steps.update({s.t_begin: s for s in gen.committed if isinstance(s, Step)})
    ordered = [steps[t] for t in sorted(steps)]
    assert len(ordered) >= 8  # 1.83 s for the first, then 0.25 s each
    assert ordered[0].first_double_support == pytest.approx(gen.params.gait.start_duration)
    for before, after in itertools.pairwise(ordered):
        assert after.t_begin == pytest.approx(before.t_end)
        assert after.first_double_support == pytest.approx(0.02)
        assert after.swing_side is before.swing_side.other
