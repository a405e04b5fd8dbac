"""Scenarios: the built-ins and the TOML format with field-named errors."""

from __future__ import annotations

import pytest

from shortcycle.exceptions import ScenarioError
from shortcycle.footsteps.commands import FootstepCommand, PostureCommand, StopCommand, VelocityCommand
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.parameters import GaitParameters
from shortcycle.scenario_library import builtin_scenarios
from shortcycle.scenarios import check_timing, cycle_taking, load_scenario

GOOD = """
name = "demo"
duration = 6.0
[[command]]
t = 0.0
type = "footsteps"
steps = [ { side = "left", x = 0.2, y = 0.095 }, { side = "right", x = 0.2, y = -0.095, duration = 1.0 } ]
[[command]]
t = 1.0
type = "velocity"
vx = 0.1
[[command]]
t = 2.0
type = "posture"
torso_pitch = 0.1
joints = { L_SHOULDER_P = -0.3 }
[[command]]
t = 3.0
type = "stop"
"""


def test_builtins_are_listed() -> None:
    names = set(builtin_scenarios())
    assert {"forward", "turn", "side", "in-place", "velocity-tour"} <= names
    forward = builtin_scenarios()["forward"]
    steps = forward.commands[0].command.footsteps
    assert len(steps) == 11  # 10 steps of 0.2 m and the closing step
    assert [s.pose.x for s in steps[:3]] == pytest.approx([0.2, 0.4, 0.6])
    assert all(s.duration == 0.8 and s.double_support == 0.1 for s in steps)


def test_toml_scenario_parses(tmp_path) -> None:
    path = tmp_path / "demo.toml"
    path.write_text(GOOD)
    scenario = load_scenario(str(path))
    kinds = [type(c.command) for c in scenario.commands]
    assert kinds == [FootstepCommand, VelocityCommand, PostureCommand, StopCommand]
    assert scenario.commands[0].command.footsteps[1].duration == 1.0
    assert scenario.duration == 6.0


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (("x = 0.2, y = 0.095", 'x = "far", y = 0.095'), "command[0].steps[0].x"),
        (("x = 0.2, y = 0.095", "y = 0.095"), "command[0].steps[0].x"),
        (('side = "left"', 'side = "middle"'), "command[0].steps[0].side"),
        (("duration = 1.0", "duration = -1.0"), "command[0].steps[1].duration"),
        (("vx = 0.1", "vx = nan"), "command[1].vx"),
        (("vx = 0.1", "speed = 0.1"), "command[1].speed"),
        (('type = "stop"', 'type = "dance"'), "command[3].type"),
        (("L_SHOULDER_P = -0.3", "L_SHOULDER_X = -0.3"), "command[2].joints.L_SHOULDER_X"),
        (("L_SHOULDER_P = -0.3", "L_SHOULDER_P = 9.0"), "command[2].joints.L_SHOULDER_P"),
        (("t = 3.0", "t = 0.5"), "command[3].t"),  # before the one above it
        (("duration = 6.0", "duration = -6.0"), "scenario.duration"),
    ],
)
def test_bad_fields_are_named(tmp_path, change, field) -> None:
    old, new = change
    assert old in GOOD
    path = tmp_path / "bad.toml"
    path.write_text(GOOD.replace(old, new, 1))
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(path))
    assert info.value.field == field


def test_not_toml_and_missing_file_are_errors(tmp_path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text("[[command]\nt = ")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(str(path))
    with pytest.raises(ScenarioError, match="neither a built-in"):
        load_scenario(str(tmp_path / "missing.toml"))


def _scenario(tmp_path, text: str):
    path = tmp_path / "s.toml"
    path.write_text(text)
    return load_scenario(str(path))


def _refused_field(tmp_path, text: str) -> str:
    with pytest.raises(ScenarioError) as info:
        _scenario(tmp_path, text)
    return info.value.field


def test_builtins_lose_no_command() -> None:
    gait = GaitParameters()
    for scenario in builtin_scenarios().values():
        check_timing(scenario.commands, scenario.duration, gait)


def test_a_command_is_taken_by_the_first_cycle_at_or_after_it() -> None:
    assert [cycle_taking(t, 0.02) for t in (0.0, 0.01, 0.02, 1.0, 1.01, 1.02, 0.06)] == [
        0,
        1,
        1,
        50,
        51,
        51,
        3,
    ]


def test_a_command_after_the_last_cycle_is_refused(tmp_path) -> None:
    assert _refused_field(tmp_path, GOOD.replace("t = 3.0", "t = 6.5")) == "command[3].t"
    assert _refused_field(tmp_path, GOOD.replace("t = 3.0", "t = 5.99")) == "command[3].t"
    with pytest.raises(
        ScenarioError, match=r"after the scenario's last cycle at 5\.98 s \(duration 6\.0 s\)"
    ):
        _scenario(tmp_path, GOOD.replace("t = 3.0", "t = 6.5"))
    assert _scenario(tmp_path, GOOD.replace("t = 3.0", "t = 5.98")).commands[-1].t == 5.98


def test_two_walking_commands_in_one_cycle_are_refused(tmp_path) -> None:
    assert _refused_field(tmp_path, GOOD.replace("t = 1.0", "t = 0.0")) == "command[1].t"
    one_cycle = GOOD.replace("t = 0.0", "t = 0.005").replace("t = 1.0", "t = 0.02")  # both taken at 0.02 s
    assert _refused_field(tmp_path, one_cycle) == "command[1].t"
    with pytest.raises(ScenarioError, match=r"only the later walking command would take effect"):
        _scenario(tmp_path, one_cycle)
    assert len(_scenario(tmp_path, GOOD.replace("t = 1.0", "t = 0.01")).commands) == 4


def test_posture_and_walking_commands_at_the_same_time_both_act(tmp_path) -> None:
    scenario = _scenario(tmp_path, GOOD.replace("t = 2.0", "t = 1.0"))
    assert [c.t for c in scenario.commands] == [0.0, 1.0, 1.0, 3.0]


def test_two_postures_in_one_cycle_may_not_set_the_same_channel(tmp_path) -> None:
    extra = '[[command]]\nt = 2.0\ntype = "posture"\n'
    base = GOOD.replace('[[command]]\nt = 3.0\ntype = "stop"\n', "")
    assert _refused_field(tmp_path, base + extra + "torso_pitch = 0.2\n") == "command[3].torso_pitch"
    joints = extra + "joints = { L_SHOULDER_P = 0.1 }\n"
    assert _refused_field(tmp_path, base + joints) == "command[3].joints.L_SHOULDER_P"
    other = extra + "torso_roll = 0.1\njoints = { R_SHOULDER_P = 0.1 }\n"
    assert len(_scenario(tmp_path, base + other).commands) == 4


def test_a_posture_command_that_changes_nothing_is_refused(tmp_path) -> None:
    base = GOOD.replace('[[command]]\nt = 3.0\ntype = "stop"\n', "")
    assert _refused_field(tmp_path, base + '[[command]]\nt = 2.5\ntype = "posture"\n') == "command[3].posture"


def test_an_empty_footstep_list_is_refused(tmp_path) -> None:
    empty = GOOD.replace(
        'steps = [ { side = "left", x = 0.2, y = 0.095 }, '
        '{ side = "right", x = 0.2, y = -0.095, duration = 1.0 } ]',
        "steps = []",
    )
    assert _refused_field(tmp_path, empty) == "command[0].steps"


def test_two_footsteps_of_the_same_side_are_both_taken(table) -> None:
    """Nothing is dropped: the left foot steps twice, then the right (the second left landing,
    0.2 m beyond the first from the same support, is clamped to the region and reported)."""
    from shortcycle.footsteps.step import Step
    from shortcycle.generation.generator import PatternGenerator

    gen = PatternGenerator(table=table)
    gen.submit(
        FootstepCommand(
            (
                Footstep(Side.LEFT, Pose2D(0.2, 0.095), 0.8, 0.1),
                Footstep(Side.LEFT, Pose2D(0.4, 0.095), 0.8, 0.1),
                Footstep(Side.RIGHT, Pose2D(0.4, -0.095), 0.8, 0.1),
            )
        )
    )
    steps: dict[float, Step] = {}
    while gen.t < 6.0:
        gen.cycle()
        steps.update({s.t_begin: s for s in gen.committed if isinstance(s, Step)})
    sides = [steps[t].swing_side for t in sorted(steps)]
    assert sides[:3] == [Side.LEFT, Side.LEFT, Side.RIGHT]
    assert any(e.kind == "clamped" for e in gen.events)


def test_velocity_step_duration_is_checked_with_the_gait_default(tmp_path) -> None:
    assert _refused_field(tmp_path, GOOD.replace("vx = 0.1", "vx = 0.1\nstep_duration = 0.25")) == (
        "command[1].step_duration"
    )
    assert _scenario(tmp_path, GOOD.replace("vx = 0.1", "vx = 0.1\nstep_duration = 0.35"))


def test_name_and_description_must_be_strings(tmp_path) -> None:
    assert _refused_field(tmp_path, GOOD.replace('name = "demo"', "name = 5")) == "scenario.name"
    assert _refused_field(tmp_path, GOOD.replace('name = "demo"', 'name = " "')) == "scenario.name"


def test_every_builtin_scenario_is_accepted_by_the_generator(table) -> None:
    """No built-in command is refused (a refused first command leaves the robot standing)."""
    from shortcycle.generation.generator import PatternGenerator

    gen = PatternGenerator(table=table, whole_body=False)
    for scenario in builtin_scenarios().values():
        for timed in scenario.commands:
            gen.submit(timed.command)  # raises CommandError if refused
    assert not any(e.kind == "refused" for e in gen.events)


def test_the_short_stepping_has_its_own_timing_whatever_the_robots_gait() -> None:
    """A robot whose double support (0.5 s) is as long as the short steps still loads every
    built-in scenario: ``stepping-short`` brings its own double support."""
    from shortcycle.parameters import GaitParameters
    from shortcycle.scenario_library import SHORT_DOUBLE_SUPPORT, SHORT_STEP, builtin_scenarios

    slow = GaitParameters(step_duration=1.2, double_support_duration=0.5)
    steps = builtin_scenarios(slow)["stepping-short"].commands[0].command.footsteps  # type: ignore[union-attr]
    assert {(s.duration, s.double_support) for s in steps} == {(SHORT_STEP, SHORT_DOUBLE_SUPPORT)}


def test_a_builtin_scenario_is_checked_against_the_robot_as_a_file_is(tmp_path) -> None:
    """posture-walk turns JVRC-1's shoulders: on a robot whose joints are named otherwise
    (TALOS) it is refused before the run, naming the command, not dropped command by
    command as the run goes."""
    from talos_like import write_talos_like

    with pytest.raises(ScenarioError) as info:
        load_scenario("posture-walk", robot=write_talos_like(tmp_path))
    field = "scenario posture-walk (written for JVRC-1, not talos-like), command[1].joints.L_SHOULDER_P"
    assert info.value.field == field
    load_scenario("posture-walk")  # on JVRC-1
