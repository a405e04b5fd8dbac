"""The floor's inclination and the lean into it (``feedback/floor.py``): the lean against
the inclined cart-table model worked by hand, the estimate's first-order convergence and
its gate, and in MuJoCo the ZMP offset a slope causes, against ``z_c tan θ``, mostly
removed by the lean."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from shortcycle.closed_loop import WalkingController
from shortcycle.feedback.floor import INNER, STILL, TAU, Floor, flat_on_floor, follow, lean, relative_to_floor
from shortcycle.generation.generator import PatternGenerator
from shortcycle.scenario_library import builtin_scenarios
from shortcycle.simulation.mujoco_backend import MujocoBackend
from shortcycle.simulation.perturbation import Perturbation


def floor_of(pitch: float, roll: float) -> Floor:
    """The floor of the perturbation's slope (uphill along +x by ``pitch``, +y by ``roll``):
    its normal in the gravity frame, from the simulated gravity's direction in the floor frame."""
    g = Perturbation(slope_pitch=pitch, slope_roll=roll).gravity(1.0)  # gravity, floor frame
    # the floor frame's z axis, seen from gravity's frame, is opposite to gravity: rotate it
    down = np.array([0.0, 0.0, -1.0])
    axis = np.cross(g, down)
    R = (
        pin.exp3(axis / np.linalg.norm(axis) * math.acos(float(g @ down)))
        if np.linalg.norm(axis)
        else np.eye(3)
    )
    return Floor(R @ np.array([0.0, 0.0, 1.0]))


@pytest.mark.parametrize(("pitch", "roll"), [(0.05, 0.0), (-0.05, 0.0), (0.0, 0.03), (0.04, -0.02)])
def test_the_lean_cancels_gravity_along_the_floor(pitch, roll) -> None:
    zc = 0.8
    g = Perturbation(slope_pitch=pitch, slope_roll=roll).gravity(9.81)  # floor frame
    offset = lean(floor_of(pitch, roll), zc)
    # c'' = (g_n / zc) (c - p) + a_g with a_g = g[:2], g_n = -g[2]: at rest over p, the CoM is
    # offset by -zc a_g / g_n
    assert np.allclose(offset, -zc * g[:2] / -g[2], atol=1e-12)
    if roll == 0.0:
        assert offset[0] == pytest.approx(zc * math.tan(pitch), abs=1e-12)  # uphill
    assert np.allclose(relative_to_floor(floor_of(pitch, roll), floor_of(pitch, roll).rotation()), np.eye(3))


def test_the_estimate_follows_a_flat_sole_with_its_time_constant_and_ignores_a_tipping_robot() -> None:
    # a sole turned by 0.3 rad, flat on a floor 0.05 rad uphill along x
    sole = pin.rpy.rpyToMatrix(0.0, -0.05, 0.0) @ pin.rpy.rpyToMatrix(0.0, 0.0, 0.3)
    floor = Floor.level()
    for _ in range(round(TAU / 0.001)):
        floor = follow(floor, sole, 0.0, 0.001)
    tilt = math.atan2(-floor.normal[0], floor.normal[2])
    assert tilt == pytest.approx(0.05 * (1.0 - math.exp(-1.0)), rel=0.01)  # 63 % after one TAU
    assert follow(floor, sole, STILL * 1.5, 0.001) == floor  # the pelvis tips: no change
    assert follow(floor, pin.rpy.rpyToMatrix(0.0, 0.5, 0.0), 0.0, 0.001) == floor  # too steep: a foot on edge


def test_a_sole_is_flat_while_its_centre_of_pressure_is_inside() -> None:
    half = (0.11, 0.05)
    weight = np.array([0.0, 0.0, 600.0])

    def torque_at(x, y):  # the torque about the sole centre of 600 N pressing at (x, y)
        return np.cross([x, y, 0.0], weight)

    assert flat_on_floor(weight, torque_at(0.02, -0.01), half)
    assert not flat_on_floor(weight, torque_at(-0.105, 0.0), half)  # on the heel
    assert not flat_on_floor(weight, torque_at(0.0, INNER * 0.05 + 1e-3), half)  # at the outer edge
    assert not flat_on_floor(np.array([0.0, 0.0, 10.0]), np.zeros(3), half)  # unloaded


@pytest.mark.slow
def test_on_a_slope_the_lean_removes_most_of_the_zmp_offset(table) -> None:
    slope = 0.05
    offsets = {}
    for follow_floor in (False, True):
        gen = PatternGenerator(table=table)
        backend = MujocoBackend(
            joint_names=gen.robot.joint_names, perturbation=Perturbation(slope_pitch=slope)
        )
        result = WalkingController(gen, backend, follow_floor=follow_floor).run(
            replace(builtin_scenarios()["in-place"], duration=4.0)
        )
        assert not result.fell
        t = np.array(result.log.t)
        error = np.array(result.log.zmp) - np.array(result.log.zmp_reference)
        offsets[follow_floor] = float(np.nanmean(error[t >= 1.6, 0]))  # stepping in place
    expected = -gen.com_height * math.tan(slope)  # downhill: -zc tan θ, about -43 mm
    # the floor taken as level: the ZMP sits downhill by zc tan θ (within 15 %: the real robot
    # is not a cart-table, its CoM height is not quite zc)
    assert offsets[False] == pytest.approx(expected, rel=0.15)
    # leaning into it: under 40 % of it is left (measured 27 %: the floor estimate converges
    # with a 1 s time constant, the orientation estimate's own error is a few mrad)
    assert abs(offsets[True]) < 0.4 * abs(expected)


@pytest.mark.slow
def test_uphill_the_walk_tour_keeps_its_legs_within_reach(table) -> None:
    """On a 0.025 rad slope the adjustment moves the walk's landings back, so its last forward
    stride (to the commanded 3.2 m) grows to 0.24 m with the pelvis left behind the CoM. With
    a pelvis height kept whatever the stride, that leg stretched out of reach for 0.3 s, the
    multibody ZMP of the clamped leg was off by decimetres, and the robot fell at 16.5 s;
    the pelvis comes down instead (robot file ``knee_margin``) and no leg is clamped."""
    gen = PatternGenerator(table=table)
    backend = MujocoBackend(joint_names=gen.robot.joint_names, perturbation=Perturbation(slope_pitch=0.025))
    result = WalkingController(gen, backend).run(builtin_scenarios()["walk-tour"])
    assert not result.fell
    assert not [e for e in gen.events if e.kind == "unreachable"]
