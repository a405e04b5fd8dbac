"""The compiled feedback of one control period (``feedback/period.py``): its rotation against
pinocchio's exponential map, and the whole period against the feedback's functions called
one by one as the loop called them before it was compiled (the orientation's alignment
gains, which sole is loaded, when the floor is followed, the lean)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from fake_backend import KinematicBackend
from shortcycle.closed_loop import WalkingController
from shortcycle.feedback import period as fp
from shortcycle.feedback.attitude import ALIGN_TIME, K_ALIGN, K_P, TRUST, TRUST_ALIGN, Attitude, G, propagate
from shortcycle.feedback.floor import STEEPEST, Floor, flat_on_floor, follow, lean
from shortcycle.feedback.soles import reference_sole, soles_on_floor
from shortcycle.feedback.torso import TorsoFeedback
from shortcycle.feedback.zmp import zmp_on_feet
from shortcycle.generation.generator import PatternGenerator


@pytest.mark.parametrize("scale", [0.0, 1e-12, 1e-6, 1e-3, 0.1, 1.0, 3.0])
def test_the_rotation_is_pinocchios_exponential_map(scale) -> None:
    rng = np.random.default_rng(7)
    out = np.empty((3, 3))
    for _ in range(50):
        w = scale * rng.normal(size=3)
        fp.exp3(w[0], w[1], w[2], out)
        # entries of at most 1 (and the angle's rounding): a few units of the last place
        np.testing.assert_allclose(out, pin.exp3(w), rtol=0, atol=1.8e-15 * max(1.0, scale))


def one_by_one(
    controller: WalkingController, s: np.ndarray, m: np.ndarray, q: np.ndarray, zc: float, cpp: np.ndarray
) -> np.ndarray:
    """The period with the feedback's functions, as the loop ran them one after the other."""
    dt, t = controller.backend.dt, m[fp.IN_T]
    f = s[fp.S_FORCE]
    attitude = Attitude(s[fp.S_ROTATION].reshape(3, 3), None if math.isnan(f[0]) else f)
    gains = (K_ALIGN, TRUST_ALIGN) if t < ALIGN_TIME else (K_P, TRUST)
    gyro, acc = m[fp.IN_GYRO], m[fp.IN_ACC]
    attitude = propagate(attitude, gyro, acc, dt, m[fp.IN_COM_ACC], *gains)
    planned = m[fp.IN_FEET].reshape(2, 3)
    zmp_reference = m[fp.IN_ZMP_REF]
    loaded = reference_sole(planned, zmp_reference)
    left, right = controller.soles.placements(q)
    feet = soles_on_floor(planned, left.actInv(right), loaded)
    force, torque = m[fp.IN_FORCE].reshape(2, 3), m[fp.IN_TORQUE].reshape(2, 3)
    floor = Floor(s[fp.S_NORMAL].copy())
    flat = flat_on_floor(force[loaded], torque[loaded], controller.sole_half)
    if controller.follow_floor and t >= ALIGN_TIME and flat:
        R = attitude.rotation
        rate = R @ gyro
        sole = R @ (left if loaded == 0 else right).rotation
        floor = follow(floor, sole, math.hypot(rate[0], rate[1]), dt)
    zmp = zmp_on_feet(force, torque, feet)
    feedback = TorsoFeedback(controller.feedback.k1, controller.feedback.limit, s[fp.S_CORRECTION].copy())
    correction = feedback.update(zmp, zmp_reference)
    offset = lean(floor, zc) / cpp if controller.follow_floor else np.zeros(2)
    expected = np.empty(fp.STATES)
    expected[fp.S_ROTATION] = attitude.rotation.ravel()
    expected[fp.S_FORCE] = attitude.specific_force
    expected[fp.S_NORMAL] = floor.normal
    expected[fp.S_CORRECTION] = correction
    expected[fp.S_ZMP] = zmp
    expected[fp.S_SHIFT] = correction + offset
    return expected


@pytest.mark.parametrize("follow_floor", [True, False])
def test_one_compiled_period_is_the_feedbacks_functions_one_by_one(table, follow_floor) -> None:
    gen = PatternGenerator(table=table)
    controller = WalkingController(gen, KinematicBackend(gen.robot_model), follow_floor=follow_floor)
    rng = np.random.default_rng(11)
    robot = gen.robot_model
    q0 = gen.last_configuration
    assert q0 is not None
    legs = np.concatenate([robot.leg_q[side] for side in robot.leg_q]) - 7
    followed = loaded_twice = unloaded = steep = 0
    for trial in range(400):
        s = fp.estimates(pin.exp3(rng.normal(0.0, 0.05, 3)))
        if trial % 3:
            s[fp.S_FORCE] = rng.normal(0.0, 0.5, 3) + np.array([0.0, 0.0, G])
        s[fp.S_NORMAL] = (n := np.array([*rng.normal(0.0, 0.03, 2), 1.0])) / np.linalg.norm(n)
        s[fp.S_CORRECTION] = rng.uniform(-0.06, 0.06, 2)  # beyond the limit too
        q = q0[7:].copy()
        q[legs] += rng.normal(0.0, 0.05, legs.size)  # the legs near their walking angles
        if trial % 5 == 0:  # a foot on edge: its sole steeper than the floor's estimate takes
            q[legs] += rng.choice([-1.0, 1.0], legs.size) * rng.uniform(0.15, 0.4, legs.size)
        m = np.zeros(fp.INPUTS)
        m[fp.IN_GYRO] = rng.normal(0.0, 0.08, 3)  # under and over the floor's STILL
        up = np.array([0.0, 0.0, G]) * rng.choice([0.5, 1.0, 1.2, 1.6])  # trusted and not
        m[fp.IN_ACC] = rng.normal(0.0, 1.0, 3) + up
        m[fp.IN_COM_ACC] = rng.normal(0.0, 0.5, 3)
        beside = np.array([[0.0, 0.1, 0.0], [0.0, -0.1, 0.0]])
        m[fp.IN_FEET] = (rng.normal(0.0, 0.05, (2, 3)) + beside).ravel()
        m[fp.IN_ZMP_REF] = rng.normal(0.0, 0.1, 2)
        weight = rng.choice([0.0, 10.0, 300.0, 600.0], 2)  # unloaded, under LOADED, loaded
        cop = rng.normal(0.0, 0.05, (2, 2))  # inside the sole and beyond its edges
        m[fp.IN_FORCE] = np.column_stack([rng.normal(0.0, 5.0, (2, 2)), weight]).ravel()
        yaw_torque = rng.normal(0, 1, 2)
        m[fp.IN_TORQUE] = np.column_stack([cop[:, 1] * weight, -cop[:, 0] * weight, yaw_torque]).ravel()
        m[fp.IN_T] = rng.choice([0.1, ALIGN_TIME - 1e-3, ALIGN_TIME, 3.0])
        controller.soles.homogeneous(q, m[fp.IN_LEFT], m[fp.IN_RIGHT])
        com_per_pelvis = np.array([1.1, 1.05])
        p = controller.settings(controller.backend.dt, com_per_pelvis)
        expected = one_by_one(controller, s.copy(), m, q, gen.com_height, com_per_pelvis)
        before = s.copy()
        fp.period_feedback(p, m, s)
        np.testing.assert_allclose(s, expected, rtol=0, atol=1e-12, err_msg=f"trial {trial}")
        followed += not np.array_equal(s[fp.S_NORMAL], before[fp.S_NORMAL])
        loaded = fp.loaded_sole(m[fp.IN_FEET].reshape(2, 3), m[fp.IN_ZMP_REF])
        placement = m[fp.IN_LEFT if loaded == 0 else fp.IN_RIGHT].reshape(4, 4)
        steep += bool((s[fp.S_ROTATION].reshape(3, 3) @ placement[:3, 2])[2] < math.cos(STEEPEST))
        loaded_twice += bool((weight > 20).all())
        unloaded += bool(np.isnan(s[fp.S_ZMP]).all())
    # the draws reach every branch: the floor followed (or never, not following it), both
    # soles loaded, neither
    assert (followed > 10) if follow_floor else followed == 0
    assert loaded_twice > 10 and unloaded > 10 and steep > 10
