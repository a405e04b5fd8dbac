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
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from shortcycle.exceptions import CommandError
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.parameters import MIN_SINGLE_SUPPORT, GaitParameters
from shortcycle.tomlfile import digits


@dataclass(frozen=True)
class FootstepCommand:
    """Walk through these footsteps (world frame), then stop. A list is taken as a tuple
    (the command cannot change after it is made)."""

    footsteps: tuple[Footstep, ...]

    def __post_init__(self) -> None:
        if isinstance(self.footsteps, list):
            object.__setattr__(self, "footsteps", tuple(self.footsteps))


@dataclass(frozen=True)
class VelocityCommand:
    """Walk at a velocity in the frame of the feet (joystick).

    Attributes:
        vx: Forward velocity [m/s].
        vy: Leftward velocity [m/s].
        yaw_rate: Turning rate, counter-clockwise [rad/s].
        step_duration: Step duration [s]; None for the gait default.
        double_support: Double-support duration [s]; None for the gait default.
        eased: How a change of velocity reaches the step in the air. False (the paper's
            Sec. 6): at once, the foot placement adjustment keeping the ZMP error within
            ptor. True (a joystick driven by hand): only as far as the ZMP tolerance allows
            within each cycle, the rest left to the next step
            (:mod:`~shortcycle.footsteps.shaping`).
    """

    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0
    step_duration: float | None = None
    double_support: float | None = None
    eased: bool = False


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
    """``value`` as a float, or CommandError if it is not a finite number (numpy's scalars are
    numbers too; ``True`` is not)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise CommandError(name, f"must be a number, got {value!r}")
    try:
        number = float(value)
    except OverflowError:  # an int beyond any float
        size = digits(value) if isinstance(value, int) else "many"
        raise CommandError(name, f"is a number too large (about {size} digits)") from None
    if not math.isfinite(number):
        raise CommandError(name, f"must be finite, got {number}")
    return number


#: Longest step a command may ask for [s].
MAX_STEP_DURATION = 10.0
#: Slack of the single-support check, so that 0.25 s - 0.05 s passes as 0.2 s [s].
_TIME_TOLERANCE = 1e-9


def check_duration(name: str, value: float) -> float:
    """A step duration [s] longer than MIN_SINGLE_SUPPORT (a step is a single support plus
    a double support) and at most MAX_STEP_DURATION."""
    value = check_finite(name, value)
    if not MIN_SINGLE_SUPPORT < value <= MAX_STEP_DURATION:
        raise CommandError(
            name,
            f"must be longer than {MIN_SINGLE_SUPPORT} s (the shortest single support, plus a double "
            f"support) and at most {MAX_STEP_DURATION} s, got {value} s",
        )
    return value


def check_double_support(name: str, value: float, duration: float) -> float:
    """A positive double-support duration [s] that leaves at least MIN_SINGLE_SUPPORT of
    single support in a step of ``duration`` [s]."""
    value = check_finite(name, value)
    if not value > 0.0:
        raise CommandError(name, f"must be positive, got {value} s")
    single = duration - value
    if single < MIN_SINGLE_SUPPORT - _TIME_TOLERANCE:
        raise CommandError(
            name,
            f"leaves {max(single, 0.0):.3g} s of single support in a {duration:g} s step, "
            f"at least {MIN_SINGLE_SUPPORT} s is needed (so at most {duration - MIN_SINGLE_SUPPORT:.3g} s), "
            f"got {value} s",
        )
    return value


def validate_footstep(prefix: str, step: Footstep) -> None:
    """Check one footstep; raises CommandError naming the field."""
    if not isinstance(step.pose, Pose2D):
        raise CommandError(f"{prefix}.pose", f"must be a Pose2D(x, y, yaw), got {step.pose!r}")
    for name in ("x", "y", "yaw"):
        value = check_finite(f"{prefix}.{name}", getattr(step.pose, name))
        if abs(value) > MAX_COORDINATE:
            raise CommandError(f"{prefix}.{name}", f"|{value}| is beyond {MAX_COORDINATE}")
    if not isinstance(step.side, Side):
        raise CommandError(f"{prefix}.side", f"must be Side.LEFT or Side.RIGHT, got {step.side!r}")
    duration = check_duration(f"{prefix}.duration", step.duration)
    check_double_support(f"{prefix}.double_support", step.double_support, duration)


def validate_footsteps(command: FootstepCommand) -> None:
    """Check a footstep list: at least one footstep, each valid.

    Two consecutive footsteps of the same side are taken as written: that foot steps twice
    (``walk-tour`` does so to turn on the spot after closing the feet); nothing is dropped.
    """
    if not isinstance(command.footsteps, tuple):
        raise CommandError("footsteps", "must be a tuple of Footstep")
    if not command.footsteps:
        raise CommandError("footsteps", "needs at least one footstep (send a stop command to stop)")
    for i, step in enumerate(command.footsteps):
        if not isinstance(step, Footstep):
            raise CommandError(f"footsteps[{i}]", f"must be a Footstep, got {type(step).__name__}")
        validate_footstep(f"footsteps[{i}]", step)


def validate_velocity(command: VelocityCommand, gait: GaitParameters | None = None) -> None:
    """Check a velocity command. A step duration or double support left to the gait default
    is checked with ``gait``'s value when ``gait`` is given."""
    for name in ("vx", "vy", "yaw_rate"):
        check_finite(name, getattr(command, name))
    if not isinstance(command.eased, bool):
        raise CommandError("eased", f"must be true or false, got {command.eased!r}")
    duration = MAX_STEP_DURATION if gait is None else gait.step_duration
    if command.step_duration is not None:
        duration = check_duration("step_duration", command.step_duration)
    if command.double_support is not None:
        check_double_support("double_support", command.double_support, duration)
    elif gait is not None and duration - gait.double_support_duration < MIN_SINGLE_SUPPORT - _TIME_TOLERANCE:
        raise CommandError(
            "step_duration",
            f"{duration} s leaves less than {MIN_SINGLE_SUPPORT} s of single support with the gait's "
            f"double support of {gait.double_support_duration} s (give double_support too)",
        )


def validate_posture(command: PostureCommand, upper_joints: Mapping[str, tuple[float, float]]) -> None:
    """Check the torso angles [rad] and the upper-body joint targets [rad] against their limits."""
    for name in ("torso_roll", "torso_pitch"):
        value = getattr(command, name)
        if value is not None and abs(check_finite(name, value)) > MAX_TORSO_ANGLE:
            raise CommandError(name, f"|{value}| rad is beyond the {MAX_TORSO_ANGLE} rad allowed")
    if not isinstance(command.joints, Mapping):
        raise CommandError("joints", f"must be a mapping of joint name to angle, got {command.joints!r}")
    if command.torso_roll is None and command.torso_pitch is None and not command.joints:
        raise CommandError("posture", "changes nothing: give torso_roll, torso_pitch or joints")
    for joint, value in command.joints.items():
        if joint not in upper_joints:
            raise CommandError(f"joints.{joint}", "is not an upper-body joint of the robot")
        target = check_finite(f"joints.{joint}", value)
        lower, upper = upper_joints[joint]
        if not lower <= target <= upper:
            raise CommandError(f"joints.{joint}", f"{target} rad is outside the limits [{lower}, {upper}]")


def validate_command(
    command: object, upper_joints: Mapping[str, tuple[float, float]], gait: GaitParameters | None = None
) -> None:
    """Check a command before it reaches the generator.

    Args:
        command: The command.
        upper_joints: Upper-body joint names with their (lower, upper) limits [rad].
        gait: The gait whose defaults stand in for a velocity command's missing step
            duration or double support; None checks only the values the command gives.

    Raises:
        CommandError: naming the field and the problem.
    """
    if isinstance(command, FootstepCommand):
        validate_footsteps(command)
    elif isinstance(command, VelocityCommand):
        validate_velocity(command, gait)
    elif isinstance(command, PostureCommand):
        validate_posture(command, upper_joints)
    elif not isinstance(command, StopCommand):
        raise CommandError("command", f"unknown command type {type(command).__name__}")
