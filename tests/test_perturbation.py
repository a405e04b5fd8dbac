"""Perturbations of the simulated world (simulation/perturbation.py): parsed with their
keys named, applied to the MuJoCo model as they say (checked against pinocchio's masses,
MuJoCo's own centre of mass and actuator forces), noise and delay on the sensors."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from helpers import write_stand
from shortcycle.exceptions import InputError
from shortcycle.generation.generator import PatternGenerator
from shortcycle.robot.model import RobotModel
from shortcycle.robot.robot_file import JVRC1
from shortcycle.simulation.backend import JointCommand
from shortcycle.simulation.mujoco_backend import MujocoBackend
from shortcycle.simulation.perturbation import Perturbation, parse_perturbation


def test_a_perturbation_is_read_and_its_bad_keys_named() -> None:
    p = parse_perturbation("friction=0.4, slope_pitch=0.05,seed=7")
    assert (p.friction, p.slope_pitch, p.seed) == (0.4, 0.05, 7.0)
    assert p.changed() == {"friction": 0.4, "slope_pitch": 0.05, "seed": 7.0}
    assert parse_perturbation(None) == Perturbation() == parse_perturbation("")
    for text, field in [
        ("wind=3", "--perturb wind"),
        ("friction=0.4,friction=0.5", "--perturb friction"),
        ("friction=slippery", "--perturb friction"),
        ("friction=nan", "--perturb friction"),
        ("mass_scale=7", "--perturb mass_scale"),
        ("seed=1.5", "--perturb seed"),
        ("sensor_delay=2.5", "--perturb sensor_delay"),
        ("friction", "--perturb"),
    ]:
        with pytest.raises(InputError) as info:
            parse_perturbation(text)
        assert info.value.field == field, text


@pytest.fixture(scope="module")
def q0(table):
    return PatternGenerator(table=table).last_configuration


def _backend(q0, perturbation: Perturbation) -> MujocoBackend:
    backend = MujocoBackend(JVRC1, joint_names=RobotModel().joint_names, perturbation=perturbation)
    backend.reset(q0[:3], np.array([q0[6], q0[3], q0[4], q0[5]]), q0[7:])
    return backend


def test_the_world_changes_as_the_perturbation_says(q0) -> None:
    plain = _backend(q0, Perturbation())
    p = Perturbation(slope_pitch=0.1, friction=0.3, mass_scale=1.2, torso_com_x=0.03, servo_scale=0.5)
    changed = _backend(q0, p)
    m0, m1 = plain.model, changed.model
    g = 9.81
    # uphill along +x: gravity pulls back, by g sin(pitch)
    np.testing.assert_allclose(m1.opt.gravity, [-g * math.sin(0.1), 0.0, -g * math.cos(0.1)], atol=1e-12)
    assert m1.geom("floor").friction[0] == 0.3 and m1.geom("l_sole_geom").friction[0] == 0.3
    # the masses against pinocchio's model of the URDF
    assert m1.body_mass.sum() == pytest.approx(1.2 * RobotModel().mass, rel=1e-9)
    # the whole CoM moves by the pelvis' mass share of its offset (MuJoCo's own subtree CoM)
    base = m1.body(JVRC1.base_frame).id
    mujoco.mj_forward(m0, plain.data)
    mujoco.mj_forward(m1, changed.data)
    shift = changed.data.subtree_com[0] - plain.data.subtree_com[0]
    share = m1.body_mass[base] / m1.body_mass.sum()
    R = changed.data.xmat[base].reshape(3, 3)  # the offset is in the pelvis frame
    np.testing.assert_allclose(shift, share * R @ [0.03, 0.0, 0.0], atol=1e-9)
    # the servos: half the force for the same error
    knee = plain.joint_names.index("L_KNEE")
    target = q0[7:].copy()
    target[knee] += 0.001  # 18 N m of the knee's 18000 N m/rad: within its 100 N m
    forces = []
    for backend in (plain, changed):
        backend.step(JointCommand(target, np.zeros_like(target)))
        forces.append(float(backend.data.actuator_force[backend.model.actuator("L_KNEE").id]))
    assert forces[1] == pytest.approx(0.5 * forces[0], rel=1e-9)  # both from the same state at rest


def test_noise_is_seeded_and_the_delay_is_in_periods(q0) -> None:
    noisy = [_backend(q0, Perturbation(ft_noise=5.0, gyro_noise=0.01, seed=3)) for _ in range(2)]
    plain = _backend(q0, Perturbation())
    hold = JointCommand(q0[7:].copy(), np.zeros(q0.shape[0] - 7))
    diffs = []
    for _ in range(200):
        a, b, c = (backend.step(hold) for backend in (*noisy, plain))
        np.testing.assert_array_equal(a.sole_force_local, b.sole_force_local)  # the same seed
        diffs.append(a.sole_force_local - c.sole_force_local)
    assert np.std(np.array(diffs)) == pytest.approx(5.0, rel=0.1)  # 1200 samples of 5 N
    # reset, a backend runs again as a new one: the same noise (it went on from where it was)
    noisy[0].reset(q0[:3], np.array([q0[6], q0[3], q0[4], q0[5]]), q0[7:])
    fresh = _backend(q0, Perturbation(ft_noise=5.0, gyro_noise=0.01, seed=3))
    for _ in range(5):
        np.testing.assert_array_equal(noisy[0].step(hold).sole_force_local, fresh.step(hold).sole_force_local)
    # 3 periods late: the sensors of the plain robot (the same physics) 3 periods before,
    # until then those at rest, taken at the reset; the time and the truth as they are
    late, plain = _backend(q0, Perturbation(sensor_delay=3)), _backend(q0, Perturbation())
    plains = [plain.observe()] * 3
    for _ in range(10):
        seen, now = late.step(hold), plain.step(hold)
        plains.append(now)
        before = plains[-4]
        assert seen.t == now.t == late.data.time
        np.testing.assert_array_equal(seen.base_position, now.base_position)
        np.testing.assert_array_equal(seen.sole_position, now.sole_position)
        for name in ("joint_positions", "joint_velocities", "gyro", "accelerometer", "sole_force_local"):
            np.testing.assert_array_equal(getattr(seen, name), getattr(before, name))
    assert not np.array_equal(plains[-1].joint_velocities, plains[-4].joint_velocities)  # they moved


@pytest.mark.slow
def test_a_walk_records_its_perturbation(tmp_path) -> None:
    import json

    from shortcycle.cli import main

    stand = tmp_path / "stand.toml"  # two seconds standing: the record is the point
    write_stand(stand, 2.0)
    assert (
        main(
            [
                "walk",
                str(stand),
                "--no-video",
                "--perturb",
                "friction=0.8,mass_scale=1.05",
                "--out",
                str(tmp_path / "walk"),
            ]
        )
        == 0
    )
    summary = json.loads((tmp_path / "walk" / "summary.json").read_text())
    assert summary["perturbation"] == {"friction": 0.8, "mass_scale": 1.05} and not summary["fell"]


def test_the_floor_bumps_are_where_the_height_field_says() -> None:
    """``floor_bumps``: MuJoCo's floor, probed by rays from above (mj_ray), is as high as the
    field's heights at its grid points, flat at the start, at most the amplitude."""
    from shortcycle.simulation.scene import (
        BUMPS_CELLS,
        BUMPS_CENTRE,
        BUMPS_HALF,
        SceneParameters,
        build_scene,
        bump_heights,
    )

    heights = bump_heights(0.02, seed=4)
    assert heights.min() == 0.0 and heights.max() == pytest.approx(0.02)
    model = build_scene(JVRC1, SceneParameters(floor_bumps=0.02, bumps_seed=4))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    step = 2 * BUMPS_HALF / (BUMPS_CELLS - 1)
    rng = np.random.default_rng(0)
    geomid = np.zeros(1, dtype=np.int32)
    for _ in range(50):
        row, col = rng.integers(0, BUMPS_CELLS, 2)
        x, y = BUMPS_CENTRE[0] - BUMPS_HALF + col * step, BUMPS_CENTRE[1] - BUMPS_HALF + row * step
        distance = mujoco.mj_ray(
            model, data, np.array([x, y, 1.0]), np.array([0.0, 0.0, -1.0]), None, 1, -1, geomid
        )
        assert 1.0 - distance == pytest.approx(heights[row, col], abs=1e-6)
    start = mujoco.mj_ray(
        model, data, np.array([0.1, 0.05, 1.0]), np.array([0.0, 0.0, -1.0]), None, 1, -1, geomid
    )
    assert start == pytest.approx(1.0, abs=1e-9)  # flat where the robot starts


def test_the_scenes_own_friction_stands_unless_the_perturbation_sets_one() -> None:
    """A scene of friction 0.4 got 1.0, the perturbation's default, written over it."""
    from shortcycle.simulation.scene import SceneParameters

    floor = [
        MujocoBackend(JVRC1, params=SceneParameters(friction=0.4), perturbation=p)
        .model.geom("floor")
        .friction[0]
        for p in (Perturbation(), Perturbation(friction=0.3))
    ]
    assert floor == pytest.approx([0.4, 0.3])
