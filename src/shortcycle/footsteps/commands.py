"""Upper-layer commands and their validation.

Four kinds of command may arrive at any 20 ms cycle:

* :class:`FootstepCommand` - a list of landings. The list is aligned with the
  walk by sides: if the robot is in a step and the first footstep names the
  foot now swinging, that footstep replaces the landing of the step in
  progress; otherwise the list starts with the next step.
* :class:`VelocityCommand` - walk at (vx, vy, yaw rate) in the walking frame;
  footsteps are planned every cycle (:mod:`shortcycle.footsteps.velocity_planner`).
  A zero velocity steps in place.
* :class:`PostureCommand` - torso orientation and upper-body joint targets.
* :class:`StopCommand` - finish the step in progress, bring the feet side by
  side, and stand.

Validation raises :class:`~shortcycle.exceptions.CommandError` naming the
field; the generator then keeps the last good command.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from shortcycle.exceptions import CommandError
from shortcycle.footsteps.footstep import Footstep, Side


@dataclass(frozen=True)
class FootstepCommand:
    """Walk through these footsteps (world frame), then stop."""

    footsteps: tuple[Footstep, ...]


@dataclass(frozen=True)
class VelocityCommand:
    """Walk at a velocity in the frame of the feet (joystick).

    Attributes:
        vx: Forward velocity [m/s].
        vy: Leftward velocity [m/s].
        yaw_rate: Turning rate, counter-clockwise [rad/s].
        step_duration: Step duration [s]; None for the gait default.
        double_support: Double-support duration [s]; None for the gait default.
    """

    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0
    step_duration: float | None = None
    double_support: float | None = None


@dataclass(frozen=True)
class PostureCommand:
    """Upper-body posture to reach within the posture transition time.

    Attributes:
        torso_roll: Pelvis roll relative to the walking frame [rad]; None keeps it.
        torso_pitch: Pelvis pitch relative to the walking frame [rad]; None keeps it.
        joints: Upper-body joint targets by URDF joint name [rad].
    """

    torso_roll: float | None = None
    torso_pitch: float | None = None
    joints: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class StopCommand:
    """Stop walking after the step in progress."""


Command = FootstepCommand | VelocityCommand | PostureCommand | StopCommand

#: Magnitudes beyond which a command is refused outright [m, rad, s].
MAX_COORDINATE = 1e4
MAX_TORSO_ANGLE = 0.6


def check_finite(name: str, value: object) -> float:
    """``value`` as a float, or CommandError if it is not a finite number."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise CommandError(name, f"must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise CommandError(name, f"must be finite, got {number}")
    return number


#: Shortest single support a step may have [s].
MIN_SINGLE_SUPPORT = 0.2
#: Longest step a command may ask for [s].
MAX_STEP_DURATION = 10.0


def check_duration(name: str, value: float) -> float:
    """A step duration in [MIN_SINGLE_SUPPORT, MAX_STEP_DURATION] [s]."""
    value = check_finite(name, value)
    if not MIN_SINGLE_SUPPORT <= value <= MAX_STEP_DURATION:
        raise CommandError(name, f"must be in [{MIN_SINGLE_SUPPORT}, {MAX_STEP_DURATION}] s, got {value} s")
    return value


def check_double_support(name: str, value: float, duration: float) -> float:
    """A double-support duration that leaves MIN_SINGLE_SUPPORT of single support [s]."""
    value = check_finite(name, value)
    if not 0.0 < value <= duration - MIN_SINGLE_SUPPORT:
        raise CommandError(
            name,
            f"must be in (0, {duration - MIN_SINGLE_SUPPORT:.3f}] s "
            f"(at least {MIN_SINGLE_SUPPORT} s of single support), got {value} s",
        )
    return value


def validate_footstep(prefix: str, step: Footstep) -> None:
    """Check one footstep; raises CommandError naming the field."""
    for name in ("x", "y", "yaw"):
        value = check_finite(f"{prefix}.{name}", getattr(step.pose, name))
        if abs(value) > MAX_COORDINATE:
            raise CommandError(f"{prefix}.{name}", f"|{value}| is beyond {MAX_COORDINATE}")
    if not isinstance(step.side, Side):
        raise CommandError(f"{prefix}.side", f"must be Side.LEFT or Side.RIGHT, got {step.side!r}")
    duration = check_duration(f"{prefix}.duration", step.duration)
    check_double_support(f"{prefix}.double_support", step.double_support, duration)


def validate_command(command: object, upper_joints: Mapping[str, tuple[float, float]]) -> None:
    """Check a command before it reaches the generator.

    Args:
        command: The command.
        upper_joints: Upper-body joint names with their (lower, upper) limits [rad].

    Raises:
        CommandError: naming the field and the problem.
    """
    if isinstance(command, FootstepCommand):
        if not isinstance(command.footsteps, tuple):
            raise CommandError("footsteps", "must be a tuple of Footstep")
        for i, step in enumerate(command.footsteps):
            if not isinstance(step, Footstep):
                raise CommandError(f"footsteps[{i}]", f"must be a Footstep, got {type(step).__name__}")
            validate_footstep(f"footsteps[{i}]", step)
    elif isinstance(command, VelocityCommand):
        for name in ("vx", "vy", "yaw_rate"):
            check_finite(name, getattr(command, name))
        duration = MAX_STEP_DURATION
        if command.step_duration is not None:
            duration = check_duration("step_duration", command.step_duration)
        if command.double_support is not None:
            check_double_support("double_support", command.double_support, duration)
    elif isinstance(command, PostureCommand):
        for name in ("torso_roll", "torso_pitch"):
            value = getattr(command, name)
            if value is not None and abs(check_finite(name, value)) > MAX_TORSO_ANGLE:
                raise CommandError(name, f"|{value}| rad is beyond the {MAX_TORSO_ANGLE} rad allowed")
        for joint, value in command.joints.items():
            if joint not in upper_joints:
                raise CommandError(f"joints.{joint}", "is not an upper-body joint of the robot")
            target = check_finite(f"joints.{joint}", value)
            lower, upper = upper_joints[joint]
            if not lower <= target <= upper:
                raise CommandError(
                    f"joints.{joint}", f"{target} rad is outside the limits [{lower}, {upper}]"
                )
    elif not isinstance(command, StopCommand):
        raise CommandError("command", f"unknown command type {type(command).__name__}")
