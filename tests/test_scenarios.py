"""Scenarios: the built-ins and the TOML format with field-named errors."""

from __future__ import annotations

import pytest

from shortcycle.exceptions import ScenarioError
from shortcycle.footsteps.commands import FootstepCommand, PostureCommand, StopCommand, VelocityCommand
from shortcycle.scenarios import builtin_scenarios, load_scenario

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
        (("t = 3.0", "t = 0.5"), "command"),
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
