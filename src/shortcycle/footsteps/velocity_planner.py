"""Turn a walking velocity into footsteps (joystick-style walking).

The planner is called every cycle, so a new velocity acts within 20 ms. For a
step of the foot on side S with the other foot as support, the walking frame
is the support pose moved half the foot spacing towards S (between the feet);
the landing is that frame moved, in its own axes, by

* ``dx = vx T`` forwards,
* ``2 vy T`` sideways if the step opens the legs in the direction of ``vy``
  (only the leading foot moves sideways, so the mean lateral velocity is
  ``vy``), else nothing,
* ``dyaw = 2 ω T`` likewise only when the step turns outwards,

then by another half spacing towards S. The robot so turns about the point
between its feet, and the walking frame moves at the commanded velocity also
when turning (turning in place keeps it in place). T is the step duration.
Each of these is clamped to the gait's stride limits;
:func:`plan_velocity_footstep` reports whether it clamped.
"""

from __future__ import annotations

import math

from shortcycle.footsteps.commands import VelocityCommand
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.parameters import GaitParameters


def clamp(value: float, low: float, high: float) -> float:
    """``value`` limited to [low, high]."""
    return min(max(value, low), high)


def first_swing_side(command: VelocityCommand) -> Side:
    """Which foot starts a walk: the one on the side the robot moves or turns to."""
    if command.vy < 0.0 or (command.vy == 0.0 and command.yaw_rate < 0.0):
        return Side.RIGHT
    return Side.LEFT


def step_timing(command: VelocityCommand, gait: GaitParameters) -> tuple[float, float]:
    """Step duration and double support [s] of ``command``'s steps: its own, or ``gait``'s."""
    return (
        gait.step_duration if command.step_duration is None else command.step_duration,
        gait.double_support_duration if command.double_support is None else command.double_support,
    )


def plan_velocity_footstep(
    support: Pose2D, swing_side: Side, command: VelocityCommand, gait: GaitParameters
) -> tuple[Footstep, bool]:
    """The landing of the ``swing_side`` foot for walking at ``command``.

    Args:
        support: Pose of the support sole, world frame.
        swing_side: The foot that steps.
        command: Walking velocity in the walking frame [m/s, m/s, rad/s].
        gait: Gait parameters (spacing, durations, stride limits).

    Returns:
        The footstep, and True if a stride limit clamped it.
    """
    T, ds = step_timing(command, gait)
    dx = command.vx * T
    lateral = 2.0 * command.vy * T if command.vy * swing_side.sign > 0.0 else 0.0
    dyaw = 2.0 * command.yaw_rate * T if command.yaw_rate * swing_side.sign > 0.0 else 0.0
    dx_c = clamp(dx, -gait.max_stride_backward, gait.max_stride_forward)
    lateral_c = clamp(lateral, -gait.max_stride_lateral, gait.max_stride_lateral)
    dyaw_c = clamp(dyaw, -gait.max_turn, gait.max_turn)
    clamped = not (math.isclose(dx, dx_c) and math.isclose(lateral, lateral_c) and math.isclose(dyaw, dyaw_c))
    half = 0.5 * swing_side.sign * gait.foot_spacing
    walking_frame = support.compose(0.0, half)  # between the feet: the robot turns about it
    pose = walking_frame.compose(dx_c, lateral_c, dyaw_c).compose(0.0, half)
    return Footstep(swing_side, pose, T, ds), clamped
