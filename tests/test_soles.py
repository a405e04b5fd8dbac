"""Where the controller puts the soles (``feedback/soles.py``): one sole's pose relative to
the other from the encoders, against MuJoCo's kinematics of the same scene, and the soles
placed on the floor from either one, against poses made by hand."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from shortcycle.feedback.soles import SoleKinematics, reference_sole, soles_on_floor
from shortcycle.footsteps.footstep import Side
from shortcycle.robot.model import RobotModel
from shortcycle.robot.robot_file import JVRC1
from shortcycle.simulation.scene import SOLE_SITE, build_scene


def test_the_encoders_place_one_sole_from_the_other_as_mujoco_does() -> None:
    robot = RobotModel(JVRC1)
    kinematics = SoleKinematics(robot)
    model = build_scene(JVRC1)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    names = robot.joint_names
    lower, upper = robot.model.lowerPositionLimit[7:], robot.model.upperPositionLimit[7:]
    sites = [model.site(SOLE_SITE[s]).id for s in Side]
    for _ in range(20):
        q = rng.uniform(lower, upper)
        data.qpos[:7] = (
            0.3,
            -0.2,
            0.9,
            *pin.Quaternion(pin.exp3(rng.normal(0, 0.3, 3))).coeffs()[[3, 0, 1, 2]],
        )
        for i, name in enumerate(names):
            data.qpos[model.joint(name).qposadr[0]] = q[i]
        mujoco.mj_kinematics(model, data)
        left = pin.SE3(data.site_xmat[sites[0]].reshape(3, 3), data.site_xpos[sites[0]].copy())
        right = pin.SE3(data.site_xmat[sites[1]].reshape(3, 3), data.site_xpos[sites[1]].copy())
        expected = left.actInv(right)  # independent of the base: MuJoCo placed it anywhere
        found = kinematics.relative(q)
        assert np.allclose(found.translation, expected.translation, atol=1e-9)
        assert np.allclose(found.rotation, expected.rotation, atol=1e-9)


@pytest.mark.parametrize("reference", [0, 1])
def test_the_soles_on_the_floor_from_either_reference(reference) -> None:
    truth = np.array([[0.31, 0.12, 0.4], [0.52, -0.07, -0.2]])  # x, y, yaw of each sole

    def pose(x, y, yaw):
        return pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, yaw), np.array([x, y, 0.0]))

    relative = pose(*truth[0]).actInv(pose(*truth[1]))
    planned = truth.copy()
    planned[1 - reference] += (0.05, -0.03, 0.1)  # the other sole is not where the plan has it
    feet = soles_on_floor(planned, relative, reference)
    assert np.allclose(feet, truth, atol=1e-12)


def test_the_reference_sole_is_the_one_nearer_the_zmp() -> None:
    feet = np.array([[0.0, 0.1, 0.0], [0.2, -0.1, 0.0]])
    assert reference_sole(feet, np.array([0.02, 0.08])) == 0
    assert reference_sole(feet, np.array([0.15, -0.05])) == 1
    assert reference_sole(feet, np.array([0.1, 0.0])) == 0  # halfway: the left (ties go left)
