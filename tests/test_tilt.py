"""The IMU-measured tipping of the robot and how the landing choice uses it."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from helpers import forward_command
from shortcycle.feedback.tilt import predicted_deviation_state, tilt_com_deviation
from shortcycle.footsteps.step import Step
from shortcycle.generation.generator import PatternGenerator
from shortcycle.preview.controller import PreviewController, simulate_preview
from shortcycle.robot.model import RobotModel


def _tipped(model: pin.Model, q: np.ndarray, pivot: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Configuration ``q`` rotated rigidly by ``rotation`` about the world point ``pivot``."""
    base = pin.XYZQUATToSE3(q[:7])
    about = pin.SE3(rotation, pivot - rotation @ pivot)
    out = q.copy()
    out[:7] = pin.SE3ToXYZQUAT(about * base)
    return out


@pytest.mark.parametrize("axis", [(0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.6, -0.8, 0.0)])
def test_tilt_deviation_matches_the_com_of_the_rigidly_tipped_robot(axis) -> None:
    """Tip the standing robot about a point of its heel edge and compare the CoM that
    pinocchio computes with the displacement and velocity from the IMU quantities."""
    robot = RobotModel()
    model, data = robot.model, robot.model.createData()
    q = pin.neutral(model)
    q[2] = 0.76
    com = pin.centerOfMass(model, data, q).copy()
    pivot = np.array([com[0] - 0.1, com[1], 0.0])  # the heel edge, under and behind the CoM
    u = np.array(axis) / np.linalg.norm(axis)
    angle, rate, dt = 0.02, 0.3, 1e-4  # [rad], [rad/s], [s]
    R = pin.exp3(u * angle)
    tipped = _tipped(model, q, pivot, R)
    later = _tipped(model, q, pivot, pin.exp3(u * (angle + rate * dt)))
    c1 = pin.centerOfMass(model, data, tipped).copy()
    c2 = pin.centerOfMass(model, data, later).copy()
    gyro = pin.XYZQUATToSE3(tipped[:7]).rotation.T @ (u * rate)  # in the pelvis frame
    wxyz = np.array([tipped[6], tipped[3], tipped[4], tipped[5]])
    displacement, velocity = tilt_com_deviation(wxyz, np.zeros(3), gyro, com[2])
    # the formula is first order in the angle and leaves out the CoM's offset from the
    # pivot: 0.25 mm of the 16 mm displacement, 2 mm/s of the 0.24 m/s velocity
    np.testing.assert_allclose(displacement, (c1 - com)[:2], atol=2.5e-4)
    np.testing.assert_allclose(velocity, ((c2 - c1) / dt)[:2], atol=2e-3)
    # a planned tilt equal to the measured one is no deviation
    rpy = pin.rpy.matrixToRpy(pin.XYZQUATToSE3(tipped[:7]).rotation)
    still, _ = tilt_com_deviation(wxyz, rpy, np.zeros(3), com[2])
    np.testing.assert_allclose(still, 0.0, atol=1e-12)


def test_predicted_deviation_state_carries_the_velocity() -> None:
    state = predicted_deviation_state(np.array([0.01, -0.02]), np.array([-0.3, 0.1]), 0.02)
    np.testing.assert_allclose(state, [[0.004, -0.018], [-0.3, 0.1], [0.0, 0.0]])


def test_state_response_equals_the_recursion_from_a_moved_start(table) -> None:
    """ZMP change of the closed loop for a changed start state, against two runs of the
    sample-by-sample recursion of eq. (8)."""
    rng = np.random.default_rng(3)
    controller = PreviewController(table, 72, 160)
    zh = 0.79
    gains = controller.gains(zh)
    q0 = rng.normal(size=(3, 2)) * [[0.05], [0.1], [0.5]]
    dq = rng.normal(size=(3, 2)) * [[0.02], [0.2], [0.0]]
    u_prev = rng.normal(size=2)
    pref = np.cumsum(rng.normal(scale=0.005, size=(232, 2)), axis=0)
    C = np.array([1.0, 0.0, -zh / gains.gravity])
    q_a, _ = simulate_preview(gains, q0, u_prev, pref, 10)
    q_b, _ = simulate_preview(gains, q0 + dq, u_prev, pref, 10)
    expected = np.einsum("j,kjn->kn", C, q_b - q_a)[:10]
    np.testing.assert_allclose(controller.state_response(zh, dq, 10), expected, atol=1e-10)
    # a CoM moving backwards at 0.2 m/s needs the ZMP well behind within 40 ms
    back = controller.state_response(zh, np.array([[0.0], [-0.2], [0.0]]), 5)
    assert back[4, 0] < -0.08


def _walking_generator(table) -> tuple[PatternGenerator, Step]:
    """A generator walking forward, early in the horizontal motion of a swing (after the first)."""
    gen = PatternGenerator(table=table)
    gen.submit(forward_command(6, 0.1))
    for _ in range(400):
        gen.cycle()
        steps = [i for i in gen.committed if isinstance(i, Step)]
        if steps and gen.t > 3.0 and steps[-1].ts < gen.t < 0.5 * (steps[-1].ts + steps[-1].te):
            return gen, steps[-1]
    raise AssertionError("no swing found")


def test_measured_tipping_moves_the_landing_of_the_step_in_the_air(table) -> None:
    gen, step = _walking_generator(table)
    target = step.target
    planned = gen.fork()
    for _ in range(3):
        planned.cycle()
    assert not any(e.kind == "adjusted" for e in planned.events[len(gen.events) :])
    # the robot is tipping backwards at 0.25 m/s: the same cycles move the landing back
    n_events = len(gen.events)
    deviation = predicted_deviation_state(np.array([-0.01, 0.0]), np.array([-0.25, 0.0]), 0.02)
    for _ in range(3):
        gen.cycle(deviation)
    moved = next(i for i in gen.committed if isinstance(i, Step) and i.t_begin == step.t_begin)
    assert any(e.kind == "adjusted" for e in gen.events[n_events:])
    assert moved.target.x < target.x - 0.03
    assert abs(moved.target.y - target.y) < 0.02


def test_non_finite_deviation_is_ignored_and_offsets_stay_within_the_region(table) -> None:
    gen, _ = _walking_generator(table)
    ref = gen.fork()
    a, b = gen.cycle(np.full((3, 2), math.nan)), ref.cycle()
    np.testing.assert_allclose(a.zmp_gen, b.zmp_gen)
    # a deviation far beyond any step: the stored adjustment is only what the region allows
    deviation = predicted_deviation_state(np.array([-0.1, 0.0]), np.array([-2.0, 0.0]), 0.02)
    for _ in range(4):
        gen.cycle(deviation)
    offsets = np.array([offset for _, offset in gen.state.book.offsets])
    radius = gen.params.landing.radius
    assert offsets.size and np.all(np.linalg.norm(offsets, axis=1) <= radius + 0.1 + 1e-9)
