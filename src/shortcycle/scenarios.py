"""Scenarios: timed upper-layer commands, built in or read from a TOML file.

TOML format (all values SI: m, s, rad)::

    name = "my-walk"
    description = "two steps and a bow"
    duration = 8.0                 # optional; default: until 2 s after the last command settles

    [[command]]
    t = 0.0                        # time the command is sent [s]
    type = "footsteps"             # footsteps | velocity | posture | stop
    steps = [                      # world frame, sole centre on the floor
      { side = "left",  x = 0.2, y = 0.095, yaw = 0.0, duration = 0.8, double_support = 0.1 },
      { side = "right", x = 0.2, y = -0.095 },   # duration, double_support, yaw default
    ]

    [[command]]
    t = 3.0
    type = "velocity"
    vx = 0.2                       # [m/s] forward, in the walking frame
    vy = 0.0                       # [m/s] leftward
    yaw_rate = 0.0                 # [rad/s]

    [[command]]
    t = 4.0
    type = "posture"
    torso_pitch = 0.2              # [rad], relative to the walking frame
    joints = { L_SHOULDER_P = -0.5 }

    [[command]]
    t = 6.0
    type = "stop"

Every field is checked; an error names it (``command[1].steps[0].x: ...``).

Timing rules. The generator takes the commands sent since its last cycle at
the start of each cycle (every ``gait.cycle`` = 20 ms), so a command sent at
``t`` acts from the first cycle starting at or after ``t``. A scenario is
refused (:class:`~shortcycle.exceptions.ScenarioError` naming ``command[i].t``
or the field) rather than a command silently lost when

* commands are not in time order;
* a command is taken after the last cycle of the run (``t`` later than
  ``duration - cycle``): it would never be sent;
* two walking commands (footsteps, velocity, stop) are taken in the same
  cycle: the later replaces the earlier before it acts;
* two posture commands taken in the same cycle set the same channel (torso
  roll, torso pitch or a joint): only the later value would be used.

A walking command and a posture command at the same time both act (they
drive different parts of the pattern), and so do two posture commands on
different channels. Two consecutive footsteps of the same side are both
taken: that foot steps twice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from shortcycle.exceptions import CommandError, ScenarioError, shown
from shortcycle.footsteps.commands import (
    Command,
    FootstepCommand,
    PostureCommand,
    StopCommand,
    VelocityCommand,
    validate_command,
)
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.parameters import GaitParameters
from shortcycle.robot.description import RobotDescription
from shortcycle.robot.robot_file import JVRC1
from shortcycle.tomlfile import read_toml


@dataclass(frozen=True)
class TimedCommand:
    """A command and the time it is sent [s]."""

    t: float
    command: Command


@dataclass(frozen=True)
class Scenario:
    """A named sequence of timed commands.

    Attributes:
        name: Short name.
        description: One line on what it does.
        commands: Commands in time order.
        duration: Time to run [s].
    """

    name: str
    description: str
    commands: tuple[TimedCommand, ...]
    duration: float


_KINDS = ("footsteps", "velocity", "posture", "stop")


def _number(table: dict[str, Any], key: str, where: str, default: float | None = None) -> float:
    if key not in table:
        if default is None:
            raise ScenarioError(f"{where}.{key}", "is missing")
        return default
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(f"{where}.{key}", f"must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ScenarioError(f"{where}.{key}", f"must be finite, got {value}")
    return float(value)


def _only(table: dict[str, Any], allowed: set[str], where: str) -> None:
    for key in table:
        if key not in allowed:
            raise ScenarioError(f"{where}.{key}", f"unknown field (allowed: {', '.join(sorted(allowed))})")


def _parse_command(table: Any, where: str, gait: GaitParameters) -> TimedCommand:
    if not isinstance(table, dict):
        raise ScenarioError(where, "must be a table")
    kind = table.get("type")
    if kind not in _KINDS:
        raise ScenarioError(f"{where}.type", f"must be one of {', '.join(_KINDS)}, got {kind!r}")
    t = _number(table, "t", where)
    if t < 0.0:
        raise ScenarioError(f"{where}.t", f"must not be negative, got {t}")
    command: Command
    if kind == "footsteps":
        _only(table, {"t", "type", "steps"}, where)
        steps = table.get("steps")
        if not isinstance(steps, list):
            raise ScenarioError(f"{where}.steps", "must be a list of tables")
        footsteps = []
        for i, step in enumerate(steps):
            w = f"{where}.steps[{i}]"
            if not isinstance(step, dict):
                raise ScenarioError(w, "must be a table")
            _only(step, {"side", "x", "y", "yaw", "duration", "double_support"}, w)
            side = step.get("side")
            if side not in ("left", "right"):
                raise ScenarioError(f"{w}.side", f'must be "left" or "right", got {side!r}')
            footsteps.append(
                Footstep(
                    Side(side),
                    Pose2D(_number(step, "x", w), _number(step, "y", w), _number(step, "yaw", w, 0.0)),
                    _number(step, "duration", w, gait.step_duration),
                    _number(step, "double_support", w, gait.double_support_duration),
                )
            )
        command = FootstepCommand(tuple(footsteps))
    elif kind == "velocity":
        _only(table, {"t", "type", "vx", "vy", "yaw_rate", "step_duration", "double_support", "eased"}, where)
        eased = table.get("eased", False)
        if not isinstance(eased, bool):
            raise ScenarioError(f"{where}.eased", f"must be true or false, got {eased!r}")
        command = VelocityCommand(
            _number(table, "vx", where, 0.0),
            _number(table, "vy", where, 0.0),
            _number(table, "yaw_rate", where, 0.0),
            _number(table, "step_duration", where) if "step_duration" in table else None,
            _number(table, "double_support", where) if "double_support" in table else None,
            eased,
        )
    elif kind == "posture":
        _only(table, {"t", "type", "torso_roll", "torso_pitch", "joints"}, where)
        joints = table.get("joints", {})
        if not isinstance(joints, dict):
            raise ScenarioError(f"{where}.joints", "must be a table of joint = angle")
        command = PostureCommand(
            _number(table, "torso_roll", where) if "torso_roll" in table else None,
            _number(table, "torso_pitch", where) if "torso_pitch" in table else None,
            {str(k): _number(joints, k, f"{where}.joints") for k in joints},
        )
    else:
        _only(table, {"t", "type"}, where)
        command = StopCommand()
    return TimedCommand(t, command)


#: Walking commands: a later one replaces the one in force.
WALKING_COMMANDS = (FootstepCommand, VelocityCommand, StopCommand)
_KIND_NAMES = {FootstepCommand: "footsteps", VelocityCommand: "velocity", PostureCommand: "posture"}


def cycle_taking(t: float, cycle: float) -> int:
    """Index of the generation cycle that takes a command sent at ``t`` [s]: the first one
    starting at or after ``t``, cycles starting every ``cycle`` [s] from 0."""
    return math.ceil((t - 1e-9) / cycle)


def _kind(command: Command) -> str:
    return _KIND_NAMES.get(type(command), "stop")


def _posture_channels(command: PostureCommand) -> list[str]:
    """Field names of the channels a posture command sets."""
    torso = [name for name in ("torso_roll", "torso_pitch") if getattr(command, name) is not None]
    return torso + [f"joints.{name}" for name in command.joints]


def check_timing(commands: tuple[TimedCommand, ...], duration: float, gait: GaitParameters) -> None:
    """Refuse commands that would be lost (see the module doc); ``duration`` [s].

    Raises:
        ScenarioError: naming ``command[i].t`` or the posture channel set twice.
    """
    for i in range(1, len(commands)):
        if commands[i].t < commands[i - 1].t:
            before = f"command[{i - 1}] at {shown(commands[i - 1].t)} s"
            raise ScenarioError(
                f"command[{i}].t", f"{shown(commands[i].t)} s is before {before}: commands go in time order"
            )
    n_cycles = max(1, round(duration / gait.cycle))
    walking: dict[int, int] = {}
    channels: dict[tuple[int, str], int] = {}
    for i, timed in enumerate(commands):
        k = cycle_taking(timed.t, gait.cycle)
        if k >= n_cycles:
            raise ScenarioError(
                f"command[{i}].t",
                f"{timed.t} s is after the scenario's last cycle at {(n_cycles - 1) * gait.cycle:g} s "
                f"(duration {duration} s): the command would never be sent",
            )
        if isinstance(timed.command, PostureCommand):
            for channel in _posture_channels(timed.command):
                if (k, channel) in channels:
                    j = channels[(k, channel)]
                    raise _same_cycle(commands, i, j, gait, f"command[{i}].{channel}", "value")
                channels[(k, channel)] = i
        elif isinstance(timed.command, WALKING_COMMANDS):
            if k in walking:
                raise _same_cycle(commands, i, walking[k], gait, f"command[{i}].t", "walking command")
            walking[k] = i


def _same_cycle(
    commands: tuple[TimedCommand, ...], i: int, j: int, gait: GaitParameters, field: str, what: str
) -> ScenarioError:
    """The error for command ``i`` taken in the same cycle as command ``j`` and overriding it."""
    late, early = commands[i], commands[j]
    return ScenarioError(
        field,
        f"{_kind(late.command)} at {late.t} s is taken in the same {1e3 * gait.cycle:g} ms cycle as "
        f"command[{j}] ({_kind(early.command)} at {early.t} s): only the later {what} would take effect",
    )


def _toml_field(field: str) -> str:
    """A command's field under its TOML name: the list ``footsteps`` is ``steps`` there."""
    return "steps" + field.removeprefix("footsteps") if field.startswith("footsteps") else field


def parse_scenario(
    data: dict[str, Any], name: str, gait: GaitParameters | None = None, robot: RobotDescription = JVRC1
) -> Scenario:
    """A scenario from parsed TOML data; every field is validated.

    Raises:
        ScenarioError: naming the field and the problem.
    """
    gait = gait or GaitParameters()
    _only(data, {"name", "description", "duration", "command"}, "scenario")
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise ScenarioError(f"scenario.{key}", f"must be a string, got {data[key]!r}")
    if "name" in data and not data["name"].strip():
        raise ScenarioError("scenario.name", "must not be empty (without it, the file's name is taken)")
    commands_raw = data.get("command")
    if not isinstance(commands_raw, list) or not commands_raw:
        raise ScenarioError("command", "a scenario needs at least one [[command]] table")
    commands = []
    for i, raw in enumerate(commands_raw):
        timed = _parse_command(raw, f"command[{i}]", gait)
        try:
            validate_command(timed.command, robot.upper_body_limits, gait)
        except CommandError as exc:
            field = _toml_field(exc.field)
            raise ScenarioError(f"command[{i}].{field}", exc.problem) from None
        commands.append(timed)
    duration = _number(data, "duration", "scenario", max(c.t for c in commands) + 12.0)
    if not gait.cycle <= duration <= 3600.0:  # the run is whole cycles: at least one
        raise ScenarioError(
            "scenario.duration", f"must be from one cycle ({gait.cycle:g} s) to 3600 s, got {duration:g} s"
        )
    check_timing(tuple(commands), duration, gait)
    return Scenario(str(data.get("name", name)), str(data.get("description", "")), tuple(commands), duration)


def load_scenario(spec: str, gait: GaitParameters | None = None, robot: RobotDescription = JVRC1) -> Scenario:
    """A built-in scenario by name, or a TOML file by path."""
    from shortcycle.scenario_library import builtin_scenarios  # built from the types above

    builtins = builtin_scenarios(gait)
    if spec in builtins:
        scenario = builtins[spec]
        for i, timed in enumerate(scenario.commands):  # as a file's are: built for JVRC-1
            try:
                validate_command(timed.command, robot.upper_body_limits, gait or GaitParameters())
            except CommandError as exc:
                where = f"scenario {spec} (written for JVRC-1, not {robot.name}), command[{i}]"
                raise ScenarioError(f"{where}.{_toml_field(exc.field)}", exc.problem) from None
        return scenario
    path = Path(spec)
    try:
        exists = path.exists()
    except OSError as exc:  # a name too long for the file system
        raise ScenarioError("scenario", f"cannot read {spec!r}: {exc.strerror or exc}") from None
    if not exists:
        raise ScenarioError(
            "scenario", f"{spec!r} is neither a built-in scenario ({', '.join(builtins)}) nor a file"
        )
    data = read_toml(path, ScenarioError, "scenario")
    return parse_scenario(data, path.stem, gait, robot)
