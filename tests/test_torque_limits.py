"""Torque limits: read from the URDF (checked against the file's XML) or the robot file, and
never exceeded by the simulated actuators, the servo and the feed-forward together (checked
against the force computed by hand from the state before each step)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from shortcycle.exceptions import InputError
from shortcycle.generation.generator import PatternGenerator
from shortcycle.robot.robot_file import JVRC1, load_robot
from shortcycle.simulation.backend import JointCommand
from shortcycle.simulation.mujoco_backend import MujocoBackend

JVRC1_FILE = Path(__file__).resolve().parent.parent / "src" / "shortcycle" / "robots" / "jvrc1.toml"


def _urdf_efforts(path: str) -> dict[str, float]:
    """``effort`` of every revolute joint of a URDF, read from its XML."""
    efforts = {}
    for joint in ET.parse(path).getroot().iter("joint"):
        limit = joint.find("limit")
        if joint.get("type") == "revolute" and limit is not None:
            efforts[joint.get("name", "")] = float(limit.get("effort", "nan"))
    return efforts


def test_the_limits_are_the_urdf_efforts_unless_the_file_names_them(tmp_path) -> None:
    assert dict(JVRC1.torque_limits) == _urdf_efforts(JVRC1.urdf_path)
    path = tmp_path / "robot.toml"
    extra = '\n[[torque_limit]]\nmatch = "*KNEE"\nlimit = 150.0\n'
    extra += '[[torque_limit]]\nmatch = "*"\nlimit = 60.0\n'
    path.write_text(JVRC1_FILE.read_text() + extra)
    limits = load_robot(path).torque_limits
    assert limits["L_KNEE"] == limits["R_KNEE"] == 150.0  # the first match wins
    assert limits["L_HIP_P"] == limits["NECK_Y"] == 60.0


@pytest.mark.parametrize(
    ("extra", "field"),
    [
        ('[[torque_limit]]\nmatch = "*"\nlimit = -5.0\n', "robot.torque_limit[0].limit"),
        ('[[torque_limit]]\nmatch = "*"\nlimit = "strong"\n', "robot.torque_limit[0].limit"),
        ('[[torque_limit]]\nmatch = "*"\n', "robot.torque_limit[0]"),
        ("torque_limit = 100.0\n", "robot.torque_limit"),
    ],
)
def test_a_malformed_torque_limit_is_refused_naming_the_field(tmp_path, extra, field) -> None:
    path = tmp_path / "robot.toml"
    text = JVRC1_FILE.read_text()
    # top-level keys before the first table, tables at the end
    text = extra + text if not extra.startswith("[[") else text + "\n" + extra
    path.write_text(text)
    with pytest.raises(InputError) as info:
        load_robot(path)
    assert info.value.field == field


def test_the_com_height_range_sets_the_gain_table_and_is_checked(tmp_path) -> None:
    path = tmp_path / "robot.toml"
    text = JVRC1_FILE.read_text()
    path.write_text(text.replace("com_height_range = [0.001, 1.0]", "com_height_range = [0.5, 1.2]"))
    preview = load_robot(path).parameters().preview
    assert (preview.zh_min, preview.zh_max) == (0.5, 1.2)
    for bad in ("[1.2, 0.5]", "[0.5]", "[-0.1, 1.0]"):
        path.write_text(text.replace("com_height_range = [0.001, 1.0]", f"com_height_range = {bad}"))
        with pytest.raises(InputError) as info:
            load_robot(path)
        assert info.value.field == "robot.com_height_range"


def test_the_actuators_exert_servo_plus_feedforward_clamped_to_the_limit(table) -> None:
    """Standing with random feed-forward torques, then a knee asked to bend 0.3 rad at once
    (18000 N m/rad x 0.3 rad: far beyond its 100 N m): every period the actuator force equals
    ``kp (q_des - q) + kv (q̇_des - q̇) + τ_ff`` from the state before the step, clipped to
    the URDF's effort; the periods at the limit are counted."""
    gen = PatternGenerator(table=table)
    q0 = gen.last_configuration
    backend = MujocoBackend(JVRC1, joint_names=gen.robot.joint_names)
    names = backend.joint_names
    backend.reset(q0[:3], np.array([q0[6], q0[3], q0[4], q0[5]]), q0[7:])
    model, data = backend.model, backend.data
    gains = np.array([JVRC1.servo_gains(n) for n in names])
    limits = np.array([_urdf_efforts(JVRC1.urdf_path)[n] for n in names])
    qadr = np.array([model.joint(n).qposadr[0] for n in names])
    vadr = np.array([model.joint(n).dofadr[0] for n in names])
    act = np.array([model.actuator(n).id for n in names])
    knee = names.index("L_KNEE")
    rng = np.random.default_rng(3)
    saturated = 0
    for step in range(60):
        torques = rng.normal(0.0, 5.0, len(names))
        velocities = rng.normal(0.0, 0.2, len(names))
        targets = q0[7:].copy()
        if step >= 10:
            targets[knee] += 0.3
        q, v = data.qpos[qadr].copy(), data.qvel[vadr].copy()
        wanted = gains[:, 0] * (targets - q) + gains[:, 1] * (velocities - v) + torques
        backend.step(JointCommand(targets, velocities, torques))
        exerted = data.actuator_force[act]
        np.testing.assert_allclose(exerted, np.clip(wanted, -limits, limits), rtol=1e-9, atol=1e-9)
        assert np.all(np.abs(exerted) <= limits)
        saturated += int(abs(wanted[knee]) > limits[knee])
    report = backend.torque_limit_report()
    assert saturated > 30
    assert report["seconds_at_limit"]["L_KNEE"] == pytest.approx(saturated * backend.dt)
    assert report["peak_nm"]["L_KNEE"] == pytest.approx(100.0)
    assert report["peak_fraction"] == pytest.approx(1.0)


def test_a_limit_above_the_urdf_effort_is_the_torque_the_joint_gets(tmp_path, table) -> None:
    """A robot file's limit above the URDF's effort (the knees at 300 N m, effort 100): MuJoCo's
    importer capped the joint's actuation at the effort after the actuator, so the knee got
    100 N m while the actuator, and the torque report, said 300. The joint's generalized
    actuator force (``qfrc_actuator``, what the dynamics integrate) is the actuator's now."""
    path = tmp_path / "robot.toml"
    path.write_text(JVRC1_FILE.read_text() + '\n[[torque_limit]]\nmatch = "*KNEE"\nlimit = 300.0\n')
    robot = load_robot(path)
    assert _urdf_efforts(robot.urdf_path)["L_KNEE"] == 100.0
    gen = PatternGenerator(table=table)
    q0 = gen.last_configuration
    backend = MujocoBackend(robot, joint_names=gen.robot.joint_names)
    names = backend.joint_names
    backend.reset(q0[:3], np.array([q0[6], q0[3], q0[4], q0[5]]), q0[7:])
    knee = names.index("L_KNEE")
    dof = backend.model.joint("L_KNEE").dofadr[0]
    targets = q0[7:].copy()
    targets[knee] += 0.3  # 18000 N m/rad x 0.3 rad: at the limit
    for _ in range(5):
        backend.step(JointCommand(targets, np.zeros(len(names)), np.zeros(len(names))))
        exerted = backend.data.actuator_force[backend.model.actuator("L_KNEE").id]
        assert abs(exerted) == pytest.approx(300.0)
        assert backend.data.qfrc_actuator[dof] == pytest.approx(exerted)


@pytest.mark.parametrize("field", ["positions", "velocities", "torques"])
def test_a_non_finite_command_never_reaches_the_servos(field) -> None:
    """NaN in the feed-forward torques went to the servos' targets (only the positions and
    the velocities were checked)."""
    backend = MujocoBackend(JVRC1, joint_names=JVRC1.joint_names)
    n = len(backend.joint_names)
    parts = {"positions": np.zeros(n), "velocities": np.zeros(n), "torques": np.zeros(n)}
    parts[field][3] = np.nan
    before = backend.data.ctrl.copy()
    with pytest.raises(InputError, match="non-finite"):
        backend.step(JointCommand(parts["positions"], parts["velocities"], parts["torques"]))
    np.testing.assert_array_equal(backend.data.ctrl, before)
