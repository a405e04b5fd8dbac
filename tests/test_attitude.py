"""The pelvis orientation estimated from the IMU (``feedback/attitude.py``): the gyro's
integral against the exponential map, the accelerometer's pull against its first-order
decay, and the estimate against MuJoCo's own orientation of the walking robot."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from shortcycle.closed_loop import WalkingController
from shortcycle.feedback import period as fp
from shortcycle.feedback.attitude import K_P, Attitude, G, propagate
from shortcycle.generation.generator import PatternGenerator
from shortcycle.scenario_library import builtin_scenarios
from shortcycle.simulation.mujoco_backend import MujocoBackend


def up_reading(rotation: np.ndarray) -> np.ndarray:
    """The accelerometer of a pelvis at rest with orientation ``rotation``: g up, pelvis frame."""
    return rotation.T @ np.array([0.0, 0.0, G])


def test_a_constant_rate_integrates_to_the_exponential_map() -> None:
    omega = np.array([0.3, -0.2, 0.5])  # rad/s, pelvis frame
    attitude = Attitude(np.eye(3))
    for _ in range(1000):  # 1 s, the accelerometer without a pull (k_p = 0)
        attitude = propagate(attitude, omega, np.zeros(3), 0.001, k_p=0.0)
    assert np.allclose(attitude.rotation, pin.exp3(omega * 1.0), atol=1e-12)


def test_the_accelerometer_pulls_a_wrong_tilt_back_with_its_time_constant() -> None:
    true = pin.rpy.rpyToMatrix(0.02, -0.03, 0.4)
    wrong = true @ pin.exp3(np.array([0.05, 0.0, 0.0]))  # 0.05 rad of roll off
    attitude = Attitude(wrong)
    for _ in range(5000):  # 5 s at rest: gyro 0, accelerometer g up
        attitude = propagate(attitude, np.zeros(3), up_reading(true), 0.001)
    error = np.linalg.norm(pin.log3(attitude.rotation @ true.T)[:2])
    # the tilt error e obeys de/dt = -k_p sin(e): tan(e/2) decays as exp(-k_p t)
    expected = 2.0 * math.atan(math.tan(0.025) * math.exp(-K_P * 5.0))
    assert error == pytest.approx(expected, rel=0.01)


def test_a_reading_far_from_g_does_not_pull() -> None:
    reading = 1.5 * up_reading(np.eye(3))  # 1.5 g, and for a while: a landing
    tilted = Attitude(pin.exp3(np.array([0.05, 0.0, 0.0])), specific_force=reading)
    after = propagate(tilted, np.zeros(3), reading, 0.001)
    assert np.array_equal(after.rotation, tilted.rotation @ pin.exp3(np.zeros(3)))


@pytest.mark.slow
def test_the_estimate_follows_mujocos_orientation_while_walking(monkeypatch, table) -> None:
    gen = PatternGenerator(table=table)
    backend = MujocoBackend(joint_names=gen.robot.joint_names)
    truth: list[np.ndarray] = []
    step = backend.step

    def observed(command, force=None):
        obs = step(command) if force is None else step(command, force)
        truth.append(obs.base_quaternion)
        return obs

    estimates: list[np.ndarray] = []
    compiled = fp.period_feedback

    def recorded(p, m, s):
        compiled(p, m, s)
        estimates.append(s[fp.S_ROTATION].reshape(3, 3).copy())

    controller = WalkingController(gen, backend)  # its kernels warmed up: not periods
    monkeypatch.setattr(backend, "step", observed)
    monkeypatch.setattr(fp, "period_feedback", recorded)
    scenario = replace(builtin_scenarios()["forward"], duration=8.0)
    result = controller.run(scenario)
    assert not result.fell and len(estimates) == len(truth) == 8000
    errors = np.array(
        [
            pin.log3(R @ Attitude.from_quaternion_wxyz(q).rotation.T)
            for R, q in zip(estimates, truth, strict=True)
        ]
    )
    # 10 mrad of tilt moves a CoM 0.8 m up by 8 mm: under half the adjustment's 20 mm tolerance
    assert np.abs(errors[:, :2]).max() < 0.010
    assert np.abs(errors[:, 2]).max() < 0.001  # yaw: the gyro's integral (exact rates)
