"""The velocity planner chained step after step: the mean velocities of the walk are the
commanded ones (footsteps/velocity_planner.py)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, seed, settings
from hypothesis import strategies as st

from shortcycle.footsteps.commands import VelocityCommand
from shortcycle.footsteps.footstep import Pose2D, Side
from shortcycle.footsteps.velocity_planner import first_swing_side, plan_velocity_footstep
from shortcycle.parameters import GaitParameters

GAIT = GaitParameters()
T = GAIT.step_duration
# the largest commands the stride limits let through unclamped: vx T, 2 vy T, 2 ω T
VX = st.floats(-GAIT.max_stride_backward / T, GAIT.max_stride_forward / T)
VY = st.floats(-GAIT.max_stride_lateral / (2 * T), GAIT.max_stride_lateral / (2 * T))
YAW_RATE = st.floats(-GAIT.max_turn / (2 * T), GAIT.max_turn / (2 * T))
START = st.builds(Pose2D, st.floats(-5, 5), st.floats(-5, 5), st.floats(-math.pi, math.pi))


def walk(command: VelocityCommand, steps: int, start: Pose2D) -> list[dict[Side, Pose2D]]:
    """The feet after each of ``steps`` steps from standing side by side at ``start``, each landing
    planned from the support foot of its step, the sides alternating from the first one."""
    half = 0.5 * GAIT.foot_spacing
    feet = {Side.LEFT: start.compose(0.0, half), Side.RIGHT: start.compose(0.0, -half)}
    history = [dict(feet)]
    side = first_swing_side(command)
    for _ in range(steps):
        footstep, clamped = plan_velocity_footstep(feet[side.other], side, command, GAIT)
        assert not clamped and footstep.side is side and footstep.duration == T
        feet[side] = footstep.pose
        history.append(dict(feet))
        side = side.other
    return history


def centre(feet: dict[Side, Pose2D]) -> Pose2D:
    """The walking frame: halfway between the soles, heading their mean yaw (computed here)."""
    left, right = feet[Side.LEFT], feet[Side.RIGHT]
    mean_yaw = left.yaw + 0.5 * math.remainder(right.yaw - left.yaw, 2 * math.pi)
    return Pose2D(0.5 * (left.x + right.x), 0.5 * (left.y + right.y), mean_yaw)


def in_frame(pose: Pose2D, frame: Pose2D) -> tuple[float, float, float]:
    c, s = math.cos(frame.yaw), math.sin(frame.yaw)
    ex, ey = pose.x - frame.x, pose.y - frame.y
    return c * ex + s * ey, -s * ex + c * ey, math.remainder(pose.yaw - frame.yaw, 2 * math.pi)


def twist(dx: float, dy: float, dyaw: float, duration: float) -> np.ndarray:
    """The constant body velocity (vx, vy, ω) that moves a frame by (dx, dy, dyaw), in its own
    frame, in ``duration`` (the logarithm of SE(2))."""
    half = 0.5 * dyaw
    a = 1.0 if abs(half) < 1e-12 else half / math.tan(half)
    return np.array([a * dx + half * dy, -half * dx + a * dy, dyaw]) / duration


@seed(8)
@settings(max_examples=200, deadline=None)
@given(vx=VX, vy=VY, start=START, steps=st.integers(2, 60))
def test_straight_walk_moves_at_the_commanded_velocity(vx, vy, start, steps) -> None:
    """Without turning, the walking frame's displacement over n steps, in the start frame, is
    n T (vx, vy) but for the stagger of the feet: the feet start side by side and the step in the
    air at the end is half a stride ahead of the other foot, so the centre lags the ideal by half
    a forward stride, |vx| T / 2, at every n; sideways only the leading foot (the first one)
    opens, so the centre is exactly n vy T from the start. Hence
    |mean vx - vx| <= |vx| / (2 n), |mean vy - vy| ~ 0."""
    history = walk(VelocityCommand(vx=vx, vy=vy), steps, start)
    dx, dy, dyaw = in_frame(centre(history[-1]), centre(history[0]))
    duration = steps * T
    assert abs(dx / duration - vx) <= abs(vx) / (2 * steps) + 1e-12
    assert abs(dy / duration - vy) <= 1e-12
    assert abs(dyaw) <= 1e-12
    # and the lag is exactly that half stride: it does not accumulate
    assert dx == pytest.approx((steps - 0.5) * vx * T, abs=1e-12)


@seed(9)
@settings(max_examples=200, deadline=None)
@given(vx=VX, vy=VY, yaw_rate=YAW_RATE, start=START, steps=st.integers(1, 60))
def test_walk_turns_at_the_commanded_rate(vx, vy, yaw_rate, start, steps) -> None:
    """The foot on the side of the turn turns by 2 ω T at its step, the other follows to the same
    yaw at the next: after n steps the feet's mean yaw has turned by n ω T, or (n - 1) ω T when
    the walk starts with the other foot (the side of vy): |mean ω - ω| <= |ω| / n."""
    command = VelocityCommand(vx=vx, vy=vy, yaw_rate=yaw_rate)
    history = walk(command, steps, start)
    turned = sum(in_frame(centre(b), centre(a))[2] for a, b in itertools.pairwise(history))
    turn_side = Side.LEFT if yaw_rate > 0.0 else Side.RIGHT
    late = yaw_rate != 0.0 and first_swing_side(command) is not turn_side
    assert turned == pytest.approx((steps - late) * yaw_rate * T, abs=1e-12)
    assert abs(turned / (steps * T) - yaw_rate) <= abs(yaw_rate) / steps + 1e-12


@pytest.mark.parametrize(
    "command",
    [VelocityCommand(yaw_rate=0.2), VelocityCommand(vx=-0.1, vy=-0.05, yaw_rate=-0.2)],
    ids=["turn-in-place", "back-right-turning-right"],
)
def test_turning_walk_moves_the_walking_frame_at_the_commanded_velocity(command) -> None:
    """The walking frame's steady two-step motion, as a constant body velocity (log of SE(2)),
    equals the command but for the turn being taken in one step of the two: the other step's
    translation is seen turned by up to φ/2 from the mean heading (φ = 2 |ω| T, the turn of the
    pair), |v| φ / 2, and the chord of the pair is shorter than its arc, |v| φ² / 12."""
    history = walk(command, 40, Pose2D(0.0, 0.0))
    v = math.hypot(command.vx, command.vy)
    phi = 2 * abs(command.yaw_rate) * T
    tolerance = v * (phi / 2 + phi**2 / 12) + 1e-9
    expected = np.array([command.vx, command.vy, command.yaw_rate])
    for a, b in zip(history[2::2], history[4::2], strict=False):
        measured = twist(*in_frame(centre(b), centre(a)), 2 * T)
        assert np.abs(measured - expected).max() <= tolerance, (measured, expected, tolerance)
