"""The built-in scenarios (``shortcycle walk --list``): straight walks, turns, side steps,
stepping in place, the velocity and posture tours, the walk-tour; and the footstep lists
they are made of. Their commands are :class:`shortcycle.scenarios.TimedCommand`."""

from __future__ import annotations

import math
from dataclasses import replace

from shortcycle.footsteps.commands import FootstepCommand, PostureCommand, StopCommand, VelocityCommand
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.parameters import GaitParameters
from shortcycle.scenarios import Scenario, TimedCommand


def straight_footsteps(
    n_steps: int,
    length: float,
    gait: GaitParameters,
    first: Side = Side.LEFT,
    x0: float = 0.0,
) -> tuple[Footstep, ...]:
    """``n_steps`` steps along x, each landing ``length`` [m] ahead of the other foot
    (negative: backwards), then a closing step that puts the feet side by side."""
    half = 0.5 * gait.foot_spacing
    steps = []
    side = first
    x = x0
    for i in range(n_steps + 1):
        x = x0 + length * min(i + 1, n_steps)
        steps.append(
            Footstep(side, Pose2D(x, side.sign * half), gait.step_duration, gait.double_support_duration)
        )
        side = side.other
    return tuple(steps)


def _walk_time(steps: tuple[Footstep, ...], gait: GaitParameters) -> float:
    return gait.start_duration + sum(s.duration for s in steps) + gait.stop_duration


def footstep_scenario(
    name: str, description: str, steps: tuple[Footstep, ...], gait: GaitParameters
) -> Scenario:
    """A scenario that sends one footstep list at t = 0 and runs until 1 s after the stop period."""
    return Scenario(
        name, description, (TimedCommand(0.0, FootstepCommand(steps)),), _walk_time(steps, gait) + 1.0
    )


def in_place_footsteps(pairs: int, gait: GaitParameters) -> tuple[Footstep, ...]:
    """``pairs`` pairs of steps in place, left first, the feet ``gait.foot_spacing`` apart."""
    half = 0.5 * gait.foot_spacing
    T, ds = gait.step_duration, gait.double_support_duration
    return tuple(Footstep(s, Pose2D(0.0, s.sign * half), T, ds) for s in [Side.LEFT, Side.RIGHT] * pairs)


#: Length of the ``stepping`` scenario [s].
STEPPING_DURATION = 12.0


def stepping_scenario(
    gait: GaitParameters, duration: float = STEPPING_DURATION, name: str = "stepping"
) -> Scenario:
    """Stepping in place on ``gait``'s steps for the whole of ``duration`` [s], never stopping
    (the push experiments': a push finds the robot stepping, whenever it comes)."""
    n = int((duration - gait.start_duration) / gait.step_duration) + 2
    steps = in_place_footsteps(n // 2 + 1, gait)
    return Scenario(
        name,
        f"stepping in place for {duration:g} s on {gait.step_duration:g} s steps, never stopping",
        (TimedCommand(0.0, FootstepCommand(steps)),),
        duration,
    )


#: Step duration and double support of the ``stepping-short`` scenario [s], whatever the
#: robot's gait: the push-timing campaign's steps, whose touch-downs come sooner.
SHORT_STEP, SHORT_DOUBLE_SUPPORT = 0.5, 0.1


def tour_footsteps(gait: GaitParameters) -> tuple[Footstep, ...]:
    """3.2 m forward in 16 steps of 0.2 m, a 90 degree turn to the left on the spot in five
    pairs of steps, 0.4 m to the right in four side steps (further from the start: the tour
    ends about 3.6 m from it), then the feet together."""
    half = 0.5 * gait.foot_spacing
    T, ds = gait.step_duration, gait.double_support_duration
    feet = {Side.LEFT: Pose2D(0.0, half), Side.RIGHT: Pose2D(0.0, -half)}
    steps: list[Footstep] = []

    def step(side: Side, pose: Pose2D) -> None:
        steps.append(Footstep(side, pose, T, ds))
        feet[side] = pose

    side = Side.LEFT
    for _ in range(16):
        step(side, feet[side.other].compose(0.2, side.sign * gait.foot_spacing))
        side = side.other
    step(side, feet[side.other].compose(0.0, side.sign * gait.foot_spacing))  # feet together
    for _ in range(5):  # turn left on the spot, pi/10 a pair
        step(Side.LEFT, feet[Side.RIGHT].compose(0.0, gait.foot_spacing, math.pi / 10))
        step(Side.RIGHT, feet[Side.LEFT].compose(0.0, -gait.foot_spacing))
    for _ in range(4):  # side steps to the right: away from the start, now behind the robot
        step(Side.RIGHT, feet[Side.LEFT].compose(0.0, -gait.foot_spacing - 0.1))
        step(Side.LEFT, feet[Side.RIGHT].compose(0.0, gait.foot_spacing))
    return tuple(steps)


def builtin_scenarios(gait: GaitParameters | None = None) -> dict[str, Scenario]:
    """The built-in scenarios by name."""
    gait = gait or GaitParameters()
    half = 0.5 * gait.foot_spacing
    T, ds = gait.step_duration, gait.double_support_duration
    scenarios: list[Scenario] = []

    forward = straight_footsteps(10, 0.2, gait)
    scenarios.append(
        footstep_scenario(
            "forward",
            "10 steps of 0.2 m forward (0.8 s per step, 0.1 s double support), then feet together",
            forward,
            gait,
        )
    )

    turn: list[Footstep] = []
    side = Side.LEFT
    for i in range(9):  # a quarter circle of 1 m radius in 8 steps, then feet together
        angle = min(i + 1, 8) * math.pi / 16
        lateral = 1.0 - side.sign * half  # distance of this foot from the circle's centre
        pose = Pose2D(math.sin(angle) * lateral, 1.0 - math.cos(angle) * lateral, angle)
        turn.append(Footstep(side, pose, T, ds))
        side = side.other
    scenarios.append(
        footstep_scenario(
            "turn",
            "a quarter circle of 1 m radius to the left in 8 steps, then feet together",
            tuple(turn),
            gait,
        )
    )

    side_steps: list[Footstep] = []
    y = 0.0
    for _ in range(4):  # four times: left foot opens 0.1 m, right foot follows
        y += 0.1
        side_steps.append(Footstep(Side.LEFT, Pose2D(0.0, y + half), T, ds))
        side_steps.append(Footstep(Side.RIGHT, Pose2D(0.0, y - half), T, ds))
    scenarios.append(
        footstep_scenario("side", "0.4 m to the left in four side steps of 0.1 m", tuple(side_steps), gait)
    )

    scenarios.append(footstep_scenario("in-place", "10 steps in place", in_place_footsteps(5, gait), gait))
    scenarios.append(stepping_scenario(gait))
    short = replace(gait, step_duration=SHORT_STEP, double_support_duration=SHORT_DOUBLE_SUPPORT)
    scenarios.append(stepping_scenario(short, name="stepping-short"))

    scenarios.append(
        footstep_scenario(
            "walk-tour",
            "3.2 m forward, a 90 degree turn on the spot, 0.4 m of side steps away from the start, "
            "stop (the walk's default)",
            tour_footsteps(gait),
            gait,
        )
    )

    tour = (
        TimedCommand(0.0, VelocityCommand(0.2, 0.0, 0.0)),
        TimedCommand(5.0, VelocityCommand(0.15, 0.0, 0.2)),
        TimedCommand(10.0, VelocityCommand(0.0, 0.05, 0.0)),
        TimedCommand(13.0, VelocityCommand(0.0, 0.0, -0.2)),
        TimedCommand(16.0, StopCommand()),
    )
    scenarios.append(
        Scenario(
            "velocity-tour",
            "joystick walk: forward, curve left, side step, turn on the spot, stop",
            tour,
            21.0,
        )
    )
    quick = (
        TimedCommand(0.0, VelocityCommand(0.5, 0.0, 0.0, step_duration=0.25, double_support=0.04)),
        TimedCommand(6.0, StopCommand()),
    )
    scenarios.append(
        Scenario(
            "quick-steps",
            "joystick at 0.5 m/s with 0.25 s steps and 0.04 s double support (the free-leg limits "
            "hold every landing back), then stop",
            quick,
            9.0,
        )
    )

    scenarios.append(
        Scenario(
            "quick-side",
            "joystick at 0.3 m/s to the left with 0.25 s steps and 0.04 s double support (the foot "
            "placement adjustment moves a landing every step), then stop",
            (
                TimedCommand(0.0, VelocityCommand(0.0, 0.3, 0.0, step_duration=0.25, double_support=0.04)),
                TimedCommand(6.0, StopCommand()),
            ),
            9.0,
        )
    )

    posture = (
        TimedCommand(0.0, VelocityCommand(0.15, 0.0, 0.0)),
        TimedCommand(
            2.5, PostureCommand(torso_pitch=0.25, joints={"L_SHOULDER_P": -0.6, "R_SHOULDER_P": 0.4})
        ),
        TimedCommand(4.5, PostureCommand(joints={"L_SHOULDER_P": 0.4, "R_SHOULDER_P": -0.6, "WAIST_Y": 0.3})),
        TimedCommand(
            6.5,
            PostureCommand(
                torso_pitch=0.0, joints={"L_SHOULDER_P": 0.0, "R_SHOULDER_P": 0.0, "WAIST_Y": 0.0}
            ),
        ),
        TimedCommand(8.5, StopCommand()),
    )
    scenarios.append(
        Scenario(
            "posture-walk",
            "walking forward while bending the torso and swinging the arms and waist",
            posture,
            13.0,
        )
    )
    return {s.name: s for s in scenarios}


# -- TOML ---------------------------------------------------------------------------------
