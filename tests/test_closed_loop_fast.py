"""The closed loop (``WalkingController``) on the fake robot of ``fake_backend.py``: fast,
deterministic, no physics.

The fake realises what it is told: joints as commanded, the base carried by the legs
from a sole fixed on the floor (its own forward kinematics), and the measured ZMP put
where the test says. Given the ZMP of the *open-loop* pattern (the generator alone, no
feedback) it is a robot that executes the pattern perfectly; then the torso feedback of
eq. (13) must see no error and the closed loop must reproduce the open-loop pattern. That
checks the loop's plumbing against an independent run: timing of measurement against
reference, interpolation, the sign and absorption of the correction, the IK of the
commanded joints (through the fake's forward kinematics). A 1 ms misalignment of
measurement and reference alone moves the patterns apart by 0.2 mm (measured), 200 times
the bound below.
"""

from __future__ import annotations

import numpy as np
import pytest

from fake_backend import KinematicBackend
from helpers import forward_command
from shortcycle.closed_loop import WalkingController
from shortcycle.exceptions import CommandError
from shortcycle.feedback.zmp import measured_zmp
from shortcycle.footsteps.commands import FootstepCommand, PostureCommand, VelocityCommand
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.generation.generator import PatternGenerator
from shortcycle.scenarios import Scenario, TimedCommand

DURATION = 5.0  # start (1.6 s), two steps of 0.8 s, the closing step, standing [s]
CYCLES = round(DURATION / 0.02)
#: The two steps forward and the closing step land here (sole centres) [m].
LANDING = {Side.LEFT: (0.4, 0.095), Side.RIGHT: (0.4, -0.095)}
#: Agreement of the closed loop on the perfect fake with the open loop [m]. What is left
#: is the rounding of the 1 ms time stamps at which the fake reads the open-loop ZMP
#: (measured 2e-7 m of ZMP error, 1e-9 m of correction, 2e-12 m between the patterns);
#: a 1 ms misalignment gives 2e-4 m.
SAME_PATTERN = 1e-6
#: The fake's base against the pattern's at the sample instants, and its soles against
#: the landings [m]: each time the fake lays a new supporting sole flat on the floor it
#: moves the base by up to its hand-over height, 2e-5 m, and by the sole's residual tilt
#: times the pelvis height (measured 1.2e-6 m over the walk). A leg solved for another
#: torso position or a correction applied with the wrong sign is millimetres.
KINEMATIC = 1e-4


def walk_scenario(*extra: TimedCommand) -> Scenario:
    """The two steps forward at t = 0, and ``extra`` commands."""
    commands = (TimedCommand(0.0, forward_command(2)), *extra)
    return Scenario(
        "fake-walk", "two steps on the fake", tuple(sorted(commands, key=lambda c: c.t)), DURATION
    )


@pytest.fixture(scope="module")
def open_loop(table):
    """The generator alone through the walk: its segments and its ZMP (Fig. 3 (i)) against time."""
    gen = PatternGenerator(table=table)
    gen.submit(forward_command(2))
    segments = [gen.cycle() for _ in range(CYCLES)]
    t = np.concatenate([s.t for s in segments])
    zmp = np.vstack([s.zmp_gen for s in segments])
    return {
        "t": t,
        "zmp": zmp,
        "base": np.vstack([s.base_pose for s in segments]),
        "joints": np.vstack([s.joints for s in segments]),
    }


def perfect_robot(open_loop) -> KinematicBackend:
    """The fake with its measured ZMP on the open-loop ZMP. An observation at time t
    follows the command of the 1 ms period before it: the ZMP of t - 1 ms."""

    def zmp(t, soles, loaded):
        s = t - 0.001
        return np.array([np.interp(s, open_loop["t"], open_loop["zmp"][:, i]) for i in range(2)])

    return KinematicBackend(zmp=zmp)


def run(table, backend, scenario, flaky_calls=(), follow_floor=True):
    gen = PatternGenerator(table=table)
    if flaky_calls:
        calls = {"n": 0}
        original = gen.cycle

        def flaky(com_deviation=None):
            calls["n"] += 1
            if calls["n"] in flaky_calls:
                raise RuntimeError("generation failed (test)")
            return original(com_deviation)

        gen.cycle = flaky  # type: ignore[method-assign]
    result = WalkingController(gen, backend, follow_floor=follow_floor).run(scenario)
    return gen, result


def final_soles(backend: KinematicBackend) -> np.ndarray:
    """Where the fake's soles are at the end, from its own forward kinematics, (2, 2)."""
    return backend.sole_positions()[:, :2]


def assert_landed(backend: KinematicBackend) -> None:
    soles = final_soles(backend)
    for i, side in enumerate(Side):
        np.testing.assert_allclose(soles[i], LANDING[side], rtol=0, atol=KINEMATIC)


def assert_supports_where_commanded(backend: KinematicBackend) -> None:
    """Each sole took over the support where it was commanded to be: the right foot where it
    stood, the first landing, the second (the closing step lands last and never hands over)."""
    expected = [(Side.RIGHT, (0.0, -0.095)), (Side.LEFT, (0.2, 0.095)), (Side.RIGHT, (0.4, -0.095))]
    assert [side for _, side, _ in backend.handovers] == [side for side, _ in expected]
    for (_, _, pose), (_, xy) in zip(backend.handovers, expected, strict=True):
        np.testing.assert_allclose(pose.translation[:2], xy, rtol=0, atol=KINEMATIC)


def pattern_base(result) -> np.ndarray:
    cols = result.pattern.columns()
    return np.column_stack([cols[f"base_{a}"] for a in ("x", "y", "z", "qw", "qx", "qy", "qz")])


def test_the_fake_puts_the_measured_zmp_where_asked(table) -> None:
    """The fake's sole wrenches against the controller's own ZMP formula (feedback/zmp.py)."""
    chosen = np.array([0.013, -0.041])
    backend = KinematicBackend(zmp=lambda t, soles, loaded: chosen)
    straight = backend.robot.neutral()[7:]
    obs = backend.reset(np.array([0.0, 0.0, 2.0]), np.array([1.0, 0.0, 0.0, 0.0]), straight)
    assert obs.sole_force[:, 2].sum() == 0.0  # hung 2 m up: nothing touches
    assert np.all(np.isnan(measured_zmp(obs.sole_force, obs.sole_torque, obs.sole_position)))
    gen = PatternGenerator(table=table)
    q0 = gen.last_configuration  # standing, both soles on the floor
    obs = backend.reset(q0[:3], np.array([q0[6], q0[3], q0[4], q0[5]]), q0[7:])
    np.testing.assert_allclose(obs.sole_position[:, 2], 0.0, atol=1e-9)
    assert obs.sole_force[:, 2].sum() == pytest.approx(backend.robot.mass * 9.81)
    np.testing.assert_allclose(measured_zmp(obs.sole_force, obs.sole_torque, obs.sole_position), chosen)
    np.testing.assert_allclose(obs.base_position, q0[:3], atol=1e-9)


def test_a_perfect_robot_walks_the_open_loop_pattern(table, open_loop) -> None:
    backend = perfect_robot(open_loop)
    # the floor taken as level: the fake's accelerometer is the second difference of its
    # kinematic base, 3 g spikes at every 10 ms sample, from which the floor's estimate reads
    # a tilt of a mrad or two and leans the torso by a fraction of a millimetre (the floor
    # estimate is tested in MuJoCo, tests/test_floor.py)
    gen, result = run(table, backend, walk_scenario(), follow_floor=False)
    assert not result.fell and result.failed_generations == 0
    assert result.sim_time == pytest.approx(DURATION, abs=1e-9)
    assert backend.steps == round(DURATION / backend.dt)
    assert not any(e.kind in ("adjusted", "refused", "continued") for e in gen.events)
    # the feedback saw nothing to correct, so the closed loop generated the open-loop pattern
    assert np.abs(np.array(result.log.correction)).max() <= SAME_PATTERN
    np.testing.assert_allclose(pattern_base(result), open_loop["base"], rtol=0, atol=SAME_PATTERN)
    np.testing.assert_allclose(result.pattern.stack("joints"), open_loop["joints"], rtol=0, atol=SAME_PATTERN)
    # the commanded joints carried the fake's base where the pattern puts it: at the second
    # sample of each cycle (10 ms in, no interpolation, no rebasing), one period later
    base = np.array(result.log.base)
    mid = 20 * np.arange(CYCLES) + 10
    np.testing.assert_allclose(base[mid, :3], open_loop["base"][1::2, :3], rtol=0, atol=KINEMATIC)
    assert base[-1, 0] - base[0, 0] > 0.35  # it walked (0.4 m of feet, the pelvis follows)
    assert_landed(backend)
    assert_supports_where_commanded(backend)


@pytest.fixture(scope="module")
def flaky_walk(table, open_loop):
    """The walk on the perfect fake with generations 96 and 97 failing: they would generate
    the cycles from t = 1.90 s and 1.92 s, mid-swing of the first step."""
    backend = perfect_robot(open_loop)
    gen, result = run(table, backend, walk_scenario(), flaky_calls=(96, 97))
    return gen, result, backend


def test_failed_generations_mid_walk_are_continued_and_counted(flaky_walk) -> None:
    gen, result, backend = flaky_walk
    assert result.failed_generations == 2
    assert all("generation failed (test)" in reason for reason in result.failures)
    continued = [e.t for e in gen.events if e.kind == "continued"]
    assert continued == pytest.approx([1.90, 1.92])
    assert not result.fell and result.sim_time == pytest.approx(DURATION, abs=1e-9)
    base = np.array(result.log.base)
    # no jump where the previous plan took over and where generation came back: the pelvis
    # moves under 0.4 m/s in this walk, at most 0.4 mm per 1 ms period (open loop: 0.37 mm)
    assert np.abs(np.diff(base[:, :3], axis=0)).max() <= 4e-4
    assert_landed(backend)


def test_a_continued_plan_goes_on_as_planned(flaky_walk) -> None:
    """On a robot that follows the plan, the previous plan going on for two cycles changes
    nothing: the generation after it starts where the plan is, sees no ZMP error beyond
    ptor, and the step in the air lands where it was commanded."""
    gen, _, backend = flaky_walk
    assert not any(e.kind == "adjusted" for e in gen.events)
    assert_supports_where_commanded(backend)


def test_bad_commands_are_refused_and_the_walk_goes_on(table, open_loop) -> None:
    backend = perfect_robot(open_loop)
    bad = (
        TimedCommand(0.5, VelocityCommand(vx=float("nan"))),
        TimedCommand(1.0, FootstepCommand((Footstep(Side.LEFT, Pose2D(0.2, 0.095), 100.0, 0.1),))),
        TimedCommand(1.9, PostureCommand(joints={"NO_SUCH_JOINT": 0.1})),
    )
    for command in bad:  # each is malformed on its own
        with pytest.raises(CommandError):
            PatternGenerator(table=table).submit(command.command)
    gen, result = run(table, backend, walk_scenario(*bad))
    refused = [e for e in gen.events if e.kind == "refused"]
    assert len(refused) == 3
    assert "vx" in refused[0].message and "duration" in refused[1].message
    assert "NO_SUCH_JOINT" in refused[2].message
    assert not result.fell and result.failed_generations == 0
    assert result.sim_time == pytest.approx(DURATION, abs=1e-9)
    # refused commands change nothing: the walk is the open-loop walk of the good command
    np.testing.assert_allclose(pattern_base(result), open_loop["base"], rtol=0, atol=SAME_PATTERN)
    assert_landed(backend)


@pytest.mark.parametrize("realtime", [False, True])
def test_a_cycle_of_three_samples_plays_its_pattern(table, monkeypatch, realtime) -> None:
    """A robot file may set ``[gait] cycle`` to any whole number of samples: with 30 ms (three
    10 ms samples a cycle, 30 control periods) the closed loop on the perfect fake plays the
    open-loop pattern, lock-step and in real time (the worker served in the loop), and the
    feet land where commanded."""
    from dataclasses import replace

    from helpers import SyncWorker
    from shortcycle.closed_loop import realtime as rt
    from shortcycle.parameters import Parameters

    defaults = Parameters()
    params = replace(defaults, gait=replace(defaults.gait, cycle=0.03))
    cycles = round(DURATION / 0.03)
    gen = PatternGenerator(params, table=table)
    gen.submit(forward_command(2))
    segments = [gen.cycle() for _ in range(cycles)]
    assert all(len(s) == 3 for s in segments)
    walk = {"t": np.concatenate([s.t for s in segments]), "zmp": np.vstack([s.zmp_gen for s in segments])}
    backend = perfect_robot(walk)
    monkeypatch.setattr(rt, "start_worker", lambda kind, planner: SyncWorker(planner))
    options = rt.RealtimeOptions(pace=False) if realtime else None
    closed = PatternGenerator(params, table=table)
    result = WalkingController(closed, backend, follow_floor=False).run(walk_scenario(), realtime=options)
    assert not result.fell and result.stop_reason is None and not result.failures
    assert result.sim_time == pytest.approx(cycles * 0.03, abs=1e-9)
    joints = np.vstack([s.joints for s in segments])
    np.testing.assert_allclose(result.pattern.stack("joints"), joints, rtol=0, atol=SAME_PATTERN)
    np.testing.assert_allclose(
        final_soles(backend), [LANDING[Side.LEFT], LANDING[Side.RIGHT]], atol=KINEMATIC
    )


class SunkPelvis(KinematicBackend):
    """The fake, its pelvis reported ``sink`` [m] lower than where its legs carry it."""

    def __init__(self, sink: float) -> None:
        super().__init__()
        self.sink = np.array([0.0, 0.0, sink])

    def step(self, command, push_force=None):
        obs = super().step(command, push_force)
        return obs._replace(base_position=obs.base_position - self.sink)


def test_a_fall_is_the_pelvis_below_the_robot_s_own_fall_height(table) -> None:
    """The fall height is 0.5 m for the built-in robots and a share of a smaller robot's
    walking pelvis height. JVRC-1 told to walk with its pelvis at 0.7 m (0.455 m of fall
    height): the loop goes on with the pelvis read 15 mm above that, below 0.5 m, and stops
    with it read 15 mm below."""
    import dataclasses
    import tomllib
    from importlib.resources import files

    from shortcycle.closed_loop.controller import FALL_HEIGHT, FALL_SHARE, fall_height
    from shortcycle.robot.robot_file import JVRC1

    for name in ("jvrc1", "talos"):  # their walking pelvis heights, from the robot files
        robot = tomllib.loads(files("shortcycle.robots").joinpath(f"{name}.toml").read_text())
        assert fall_height(robot["pelvis_height"]) == FALL_HEIGHT
    low = dataclasses.replace(JVRC1, pelvis_height=0.7)
    height = fall_height(low.pelvis_height)
    assert height == pytest.approx(FALL_SHARE * 0.7) and height < FALL_HEIGHT - 0.03
    standing = Scenario("stand", "standing", (), 0.3)
    fell = {}
    for above in (0.015, -0.015):
        sink = low.pelvis_height - (height + above)  # the fake's legs carry the pelvis at 0.7 m
        gen = PatternGenerator(robot=low, table=table)
        fell[above] = WalkingController(gen, SunkPelvis(sink)).run(standing).fell
    assert fell == {0.015: False, -0.015: True}
