"""The step timing adjustment: a touch-down brought forward in the air, the quick timing of the
steps after a push, and when they act."""

from __future__ import annotations

import math
import pickle
from dataclasses import replace

import numpy as np
import pytest

from helpers import forward_command
from shortcycle.events import EventKind
from shortcycle.exceptions import InputError
from shortcycle.feedback.tilt import predicted_deviation_state
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.footsteps.step import Step
from shortcycle.generation.generator import PatternGenerator
from shortcycle.generation.step_timing import quick_footstep, tipping_error, towards_swing_side
from shortcycle.generation.whole_body_stage import LOOK_AHEAD
from shortcycle.parameters import LandingParameters, Parameters
from shortcycle.references.feet import feet_reference
from shortcycle.swing.limits import SwingLimits
from shortcycle.swing.trajectory import swing_height

HEIGHT = 0.05  # swing height [m]
LIMITS = SwingLimits.of((1.5, 0.5, 3.0), (15.0, 5.0, 30.0))  # Table 2


def _side_step(t_begin: float = 1.0) -> Step:
    """A right step of 0.8 s opening the feet by 5 cm, lifted at t_begin + 0.05 s."""
    return Step.design(
        Side.RIGHT,
        t_begin,
        0.05,
        0.7,
        0.05,
        support=Pose2D(0.0, 0.095),
        swing_start=Pose2D(0.0, -0.095),
        target=Pose2D(0.02, -0.145),
        xy_start=0.1,
        xy_end=0.9,
    )


def _differences(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.gradient(x, t)


def test_a_descent_starts_where_the_swing_was_and_lands_at_rest() -> None:
    step = _side_step()
    t_now, t_land = 1.3, 1.6  # decided on the way up (the top at 1.4 s), touch-down 0.15 s sooner
    sooner = step.landing_sooner(t_now, t_land, HEIGHT, 0.9, LIMITS)
    assert sooner is not None and sooner.descent is not None
    before, _, _ = swing_height(np.array([t_now]), step.t_lift, step.t_land, HEIGHT)
    t = np.linspace(step.t_lift, t_land + 0.05, 4001)
    z, dz, _ = swing_height(t, sooner.t_lift, sooner.t_land, HEIGHT, sooner.descent)
    old, old_dz, _ = swing_height(t, step.t_lift, step.t_land, HEIGHT)
    # until the decision the profile planned before; the height and its rate continuous there
    early = t < t_now
    np.testing.assert_allclose(z[early], old[early])
    i = int(np.searchsorted(t, t_now))
    assert abs(z[i] - before[0]) < 1e-4 and abs(dz[i] - old_dz[i]) < 1e-3
    # the rate is the derivative of the height (finite differences, away from the ends)
    inside = (t > step.t_lift + 0.01) & (t < t_land - 0.01)
    np.testing.assert_allclose(dz[inside], _differences(t, z)[inside], atol=2e-3)
    # on the floor from the new touch-down on, arriving with no vertical speed
    assert np.all(z[t >= t_land] == 0.0)
    z_end, dz_end, ddz_end = swing_height(
        np.array([t_land - 1e-6]), step.t_lift, t_land, HEIGHT, sooner.descent
    )
    assert abs(dz_end[0]) < 1e-6 * abs(ddz_end[0]) + 1e-9  # the rate falls to zero with the time left
    assert 0.0 <= z_end[0] < 1e-12 * abs(ddz_end[0]) + 1e-15  # z ≈ z'' τ² / 2, τ = 1 µs


def test_the_foot_reaches_the_same_landing_sooner_within_the_limits() -> None:
    step = _side_step()
    t_now = 1.4
    sooner = step.landing_sooner(t_now, 1.65, HEIGHT, 0.9, LIMITS)
    assert sooner is not None
    assert sooner.target == step.target and sooner.t_land == pytest.approx(1.65)
    assert sooner.te == pytest.approx(step.t_lift + 0.9 * (1.65 - step.t_lift))
    # the horizontal motion goes on from where it was, at the speed it had
    p_old, v_old = step.plan.state(t_now)
    p_new, v_new = sooner.plan.state(t_now + 1e-9)
    np.testing.assert_allclose(p_new, p_old, atol=1e-8)
    np.testing.assert_allclose(v_new, v_old, atol=1e-6)
    # at the landing at te, at rest; within Table 2 by finite differences in the support frame
    # (the support foot is not turned: the world axes)
    t = np.linspace(t_now, sooner.te, 2001)
    down = np.linspace(sooner.t_land - 0.1, sooner.t_land, 11)
    xy = sooner.plan.position(t)
    np.testing.assert_allclose(xy[-1], [step.target.x, step.target.y, step.target.yaw], atol=1e-9)
    velocity = np.stack([_differences(t, xy[:, k]) for k in range(3)], axis=1)
    acceleration = np.stack([_differences(t, velocity[:, k]) for k in range(3)], axis=1)
    assert np.all(np.abs(velocity).max(axis=0) <= LIMITS.velocity * 1.01)
    assert np.all(np.abs(acceleration[5:-5]).max(axis=0) <= LIMITS.acceleration * 1.01)
    # the feet follow the new timing: the height planned before until the decision, on from
    # there without a jump, down at 1.65 s
    around = np.array([t_now - 0.01, t_now - 1e-6, t_now + 1e-6, t_now + 0.01])
    sampled = feet_reference(
        (sooner,), {Side.LEFT: step.support, Side.RIGHT: step.swing_start}, around, HEIGHT
    )
    planned, _, _ = swing_height(around, step.t_lift, step.t_land, HEIGHT)
    np.testing.assert_allclose(sampled.pose[:2, 1, 2], planned[:2])
    assert abs(sampled.pose[2, 1, 2] - planned[1]) < 1e-6
    assert sampled.pose[3, 1, 2] != pytest.approx(planned[3], abs=1e-5)  # its own way down
    feet = feet_reference((sooner,), {Side.LEFT: step.support, Side.RIGHT: step.swing_start}, down, HEIGHT)
    assert feet.pose[-1, 1, 2] == 0.0 and np.all(feet.pose[:-1, 1, 2] > 0.0)


def test_a_landing_moved_when_its_touch_down_came_sooner_keeps_the_foot_s_motion_before() -> None:
    """The step timing brings the touch-down forward at the cycle's start t, and the foot
    placement adjustment moves the landing in that same cycle (both replan at t): the feet
    sampled 1 ms before t (the start state's CoM acceleration, eqs. 9-11) are where the swing
    was, not held at the foot's position at t (a jump of its velocity, read as 110 m/s² of CoM
    acceleration after a bump)."""
    step = _side_step()
    t_now = 1.4
    sooner = step.landing_sooner(t_now, 1.65, HEIGHT, 0.9, LIMITS)
    assert sooner is not None
    moved, _ = sooner.with_target(Pose2D(0.03, -0.15), t_now, LIMITS)
    assert moved.target != sooner.target
    around = np.array([t_now - 0.001, t_now, t_now + 0.001])
    feet = feet_reference((moved,), {Side.LEFT: step.support, Side.RIGHT: step.swing_start}, around, HEIGHT)
    swing = feet.pose[:, 1, [0, 1, 3]]  # x, y, yaw of the right sole
    np.testing.assert_allclose(swing[0], step.plan.position(around[:1])[0], atol=1e-12)
    # no jump of velocity at t: the second difference is of the size of the cubics' accelerations
    second = (swing[2] - 2.0 * swing[1] + swing[0]) / 0.001**2
    assert np.all(np.abs(second) <= LIMITS.acceleration * 1.01)


@pytest.mark.parametrize("decided", [0.02, 0.05, 0.1, 0.2])
def test_a_touch_down_brought_forward_on_the_way_up_still_clears_the_floor(decided) -> None:
    """Decided soon after lift-off, the foot still rises to the clearance (2 cm) before it
    comes down; its height stays within [0, step height] and only goes down after the top."""
    step = _side_step()
    t_now, clearance = step.t_lift + decided, 0.02
    fast = SwingLimits.of((9, 9, 9), (99, 99, 99))
    sooner = step.landing_sooner(t_now, step.t_lift + 0.5, HEIGHT, 0.9, fast, clearance)
    assert sooner is not None and sooner.descent is not None
    t = np.linspace(step.t_lift, sooner.t_land, 2001)
    z, _, _ = swing_height(t, sooner.t_lift, sooner.t_land, HEIGHT, sooner.descent)
    assert z.max() >= clearance - 1e-6
    assert np.all(z >= -1e-12) and np.all(z <= HEIGHT + 1e-9)
    top = int(np.argmax(z))
    assert np.all(np.diff(z[:top]) >= -1e-12) and np.all(np.diff(z[top:]) <= 1e-12)
    low = bool(swing_height(np.array([t_now]), step.t_lift, step.t_land, HEIGHT)[0][0] < clearance)
    assert (sooner.descent.t_top is not None) is low  # rises first only from below the clearance


def test_no_sooner_touch_down_beyond_the_limits_or_later() -> None:
    step = _side_step()
    # 5 cm sideways left in 0.05 s asks for far more than 5 m/s²
    assert step.landing_sooner(1.35, 1.4, HEIGHT, 0.9, LIMITS) is None
    assert step.landing_sooner(1.35, step.t_land + 0.1, HEIGHT, 0.9, LIMITS) is None
    sooner = step.landing_sooner(1.35, 1.6, HEIGHT, 0.9, LIMITS)
    assert sooner is not None and sooner.landing_sooner(1.4, 1.5, HEIGHT, 0.9, LIMITS) is None  # once


@pytest.mark.parametrize(
    ("support_yaw", "error", "expected"),
    [
        (0.0, (0.0, -0.05), True),  # pushed right while the right foot swings
        (0.0, (0.0, 0.05), False),  # pushed left: towards the support foot's outer edge
        (0.0, (0.05, -0.01), False),  # mostly forward
        (math.pi / 2, (0.05, 0.0), True),  # turned left: the foot's right is +x
    ],
)
def test_the_swing_lands_sooner_only_when_the_zmp_must_go_to_its_side(support_yaw, error, expected) -> None:
    step = replace(_side_step(), support=Pose2D(0.0, 0.095, support_yaw))
    assert towards_swing_side(np.array(error), step) is expected


def test_quick_timing_only_shortens() -> None:
    landing = LandingParameters()
    long = Footstep(Side.LEFT, Pose2D(0.0, 0.1), 0.8, 0.2)
    quick = quick_footstep(long, landing)
    assert (quick.duration, quick.double_support) == (0.5, 0.1) and quick.pose == long.pose
    short = Footstep(Side.LEFT, Pose2D(0.0, 0.1), 0.25, 0.04)
    assert quick_footstep(short, landing) is short
    with pytest.raises(InputError, match=r"landing\.quick_double_support"):
        LandingParameters(quick_double_support=0.5)
    with pytest.raises(InputError, match=r"landing\.quick_error"):
        LandingParameters(quick_error=-0.01)


#: The generator's parameters with the step timing adjustment on (as by default).
QUICK = replace(Parameters(), landing=LandingParameters(quicken=True))


def _swinging(table, params: Parameters = QUICK, after_lift: float = 0.0) -> PatternGenerator:
    """A generator walking forward, the right foot in its swing (after the first steps),
    within 0.1 s from ``after_lift`` [s] after its lift-off."""
    gen = PatternGenerator(params=params, table=table)
    gen.submit(forward_command(8, 0.1))
    for _ in range(400):
        gen.cycle()
        step = gen.committed[-1] if gen.committed else None
        if isinstance(step, Step) and step.swing_side is Side.RIGHT and gen.t > 3.0:
            if step.t_lift + after_lift < gen.t < step.t_lift + after_lift + 0.1:
                return gen
    raise AssertionError("no right swing found")


def test_a_hard_push_towards_the_swing_side_brings_its_touch_down_forward(table) -> None:
    gen = _swinging(table)
    step = gen.committed[-1]
    assert isinstance(step, Step)
    calm = gen.fork()
    deviation = predicted_deviation_state(np.array([0.0, -0.02]), np.array([0.0, -0.4]), 0.02)
    n = len(gen.events)
    gen.cycle(deviation)
    quickened = [e for e in gen.events[n:] if e.kind is EventKind.QUICKENED]
    assert quickened, [e.message for e in gen.events[n:]]
    now = next(i for i in gen.committed if isinstance(i, Step) and i.t_begin == step.t_begin)
    assert now.t_land < step.t_land - 0.1 and now.descent is not None
    assert gen.state.quick_until > gen.t
    # the landing book forgot the records of the steps after it (they begin sooner now)
    assert all(key < gen.setup.rules.key(step.t_end) for key, _ in gen.state.book.commanded)
    # rule 2: the next cycle designs the steps beginning in the window on 0.5 s (the gait: 0.8 s)
    gen.cycle()
    begun = [i for i in gen.state.references.items if isinstance(i, Step) and i.t_begin >= now.t_end - 1e-9]
    quick = [s for s in begun if s.t_begin < gen.state.quick_until]
    assert quick and all(s.t_end - s.t_begin == pytest.approx(0.5) for s in quick)
    assert all(s.t_end - s.t_begin == pytest.approx(0.8) for s in begun if s not in quick)
    # the state pickles with its quickened step, and the next cycles go on alike
    copy = gen.fork()
    copy.state = pickle.loads(pickle.dumps(gen.state))
    np.testing.assert_array_equal(copy.cycle().zmp_gen, gen.cycle().zmp_gen)
    for _ in range(round((now.t_land - gen.t) / 0.02) + 2):
        segment = gen.cycle()
        assert segment.is_finite()
    assert segment.feet[0, 1, 2] == 0.0  # down since the new touch-down
    # without the push, no step timing adjustment
    calm.cycle()
    assert not any(e.kind is EventKind.QUICKENED for e in calm.events)


def test_after_te_the_touch_down_stays_where_it_was(table) -> None:
    gen = _swinging(table, after_lift=0.64)  # te: 90 % of the 0.7 s single support
    step = gen.committed[-1]
    assert isinstance(step, Step) and gen.t >= step.te
    deviation = predicted_deviation_state(np.array([0.0, -0.02]), np.array([0.0, -0.4]), 0.02)
    gen.cycle(deviation)
    assert gen.state.zmp_error > gen.params.landing.quick_error
    now = next(i for i in gen.committed if isinstance(i, Step) and i.t_begin == step.t_begin)
    assert now.t_land == step.t_land and now.descent is None


def test_pushed_towards_the_support_foot_the_swing_keeps_its_touch_down(table) -> None:
    gen = _swinging(table)
    step = gen.committed[-1]
    assert isinstance(step, Step)
    deviation = predicted_deviation_state(np.array([0.0, 0.02]), np.array([0.0, 0.4]), 0.02)
    n = len(gen.events)
    gen.cycle(deviation)
    assert gen.state.zmp_error > gen.params.landing.quick_error
    messages = [e.message for e in gen.events[n:] if e.kind is EventKind.QUICKENED]
    assert len(messages) == 1 and "steps that begin before" in messages[0]  # rule 2 only
    now = next(i for i in gen.committed if isinstance(i, Step) and i.t_begin == step.t_begin)
    assert now.t_land == step.t_land and now.descent is None


@pytest.mark.parametrize(
    "landing", [LandingParameters(quicken=False), LandingParameters(quicken=True, adjust=False)]
)
def test_the_step_timing_adjustment_can_be_turned_off(table, landing) -> None:
    gen = _swinging(table, replace(Parameters(), landing=landing))
    step = gen.committed[-1]
    deviation = predicted_deviation_state(np.array([0.0, -0.02]), np.array([0.0, -0.4]), 0.02)
    gen.cycle(deviation)
    assert gen.state.zmp_error > gen.params.landing.quick_error  # the push would have triggered it
    assert not any(e.kind is EventKind.QUICKENED for e in gen.events)
    assert gen.committed[-1].t_land == step.t_land


#: The samples the adjustment checks: the 20 ms (two samples) and the next few.
CHECKED = round(Parameters().gait.cycle / Parameters().preview.dt) + LOOK_AHEAD


def _tipping(gen: PatternGenerator, deviation: np.ndarray) -> float:
    """The tipping's share of the errors checked after the next cycle, from two runs of the main
    preview pass (from the planned start state and from it moved by ``deviation``): the loop
    is linear, so their difference is the response to the deviation alone."""
    setup, state = gen.setup, gen.state
    zh, n = state.com_height, CHECKED
    reference = np.zeros((setup.main.n_reference, 2))  # any: the loop is linear
    q0, u = np.asarray(state.com.q), np.asarray(state.com.u_prev)
    moved = setup.main.run(zh, q0 + deviation, u, reference).p[:n]
    planned = setup.main.run(zh, q0, u, reference).p[:n]
    return float(np.linalg.norm(moved - planned, axis=1).max())


def test_the_tipping_error_is_the_preview_loops_answer_to_the_deviation(table) -> None:
    gen = _swinging(table)
    deviation = predicted_deviation_state(np.array([0.0, -0.02]), np.array([0.0, -0.4]), 0.02)
    expected = _tipping(gen, deviation)
    assert tipping_error(gen.setup, gen.state, deviation, CHECKED) == pytest.approx(expected, rel=1e-9)
    assert tipping_error(gen.setup, gen.state, np.full((3, 2), np.nan), 7) == 0.0  # nothing measured


def test_errors_without_as_much_tipping_leave_the_timing(table) -> None:
    """The errors beyond quick_error, but the ZMP change of the robot's tipping alone below
    quick_tipping: no step timing adjustment; the same tipping made larger: one (the threshold
    acts, and in metres of ZMP). quick_error is lowered to 30 mm: the adjustment leaves 39 mm
    here (the errors must exceed it for the tipping's threshold to be what decides)."""
    gen = _swinging(table, replace(QUICK, landing=replace(QUICK.landing, quick_error=0.03)))
    step = gen.committed[-1]
    assert isinstance(step, Step)
    unit = predicted_deviation_state(np.array([0.0, -0.02]), np.array([0.0, -0.4]), 0.02)
    share = _tipping(gen, unit)
    tipping = gen.params.landing.quick_tipping
    for scale, quickened in ((0.95, False), (1.3, True)):
        trial = gen.fork()
        n = len(trial.events)
        trial.cycle(unit * (scale * tipping / share))
        assert trial.state.zmp_error > trial.params.landing.quick_error  # the errors alone would act
        assert any(e.kind is EventKind.QUICKENED for e in trial.events[n:]) is quickened


def test_without_a_measured_tipping_the_timing_stays(table) -> None:
    """A plan, or the closed loop without its tilt term, measures no tipping: however large the
    error, no step timing adjustment; the same error with a tipping beyond quick_tipping: one."""
    from shortcycle.generation.step_timing import adjust_timing

    gen = _swinging(table)
    worst = np.array([0.0, -0.2])  # 200 mm, five times quick_error, towards the swing foot
    state, events = adjust_timing(gen.setup, gen.state, worst, None, CHECKED)
    assert state is gen.state and events == ()
    unit = predicted_deviation_state(np.array([0.0, -0.02]), np.array([0.0, -0.4]), 0.02)
    deviation = unit * (2.0 * gen.params.landing.quick_tipping / _tipping(gen, unit))
    state, events = adjust_timing(gen.setup, gen.state, worst, deviation, CHECKED)
    assert events and all(e.kind is EventKind.QUICKENED for e in events)
