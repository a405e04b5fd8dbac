"""Robot model, leg IK and multibody ZMP against independent computations."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from shortcycle.exceptions import InputError
from shortcycle.footsteps.footstep import Side
from shortcycle.robot.model import RobotModel
from shortcycle.robot.whole_body import WholeBody
from shortcycle.simulation.mjcf import robot_spec
from talos_like import write_talos_like


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel()


@pytest.fixture(scope="module")
def body(robot) -> WholeBody:
    return WholeBody(robot)


#: Sampling bounds of the leg angles, hip to ankle, per axis order (hip, ankle), inside the
#: limits of both robots and with the knee bent past its longest-leg angle (the branch the
#: IK takes).
LEG_SAMPLING = {
    (0, 0): ([-1.5, -0.3, -0.4, 0.2, -0.5, -1.0], [0.6, 0.3, 0.4, 2.2, 0.5, 0.8]),
    (1, 1): ([-0.3, -0.3, -1.5, 0.2, -1.0, -0.4], [0.3, 0.3, 0.5, 2.2, 0.6, 0.4]),
}


@pytest.fixture(scope="module")
def talos_like(tmp_path_factory) -> tuple[RobotModel, WholeBody]:
    robot = RobotModel(write_talos_like(tmp_path_factory.mktemp("talos")))
    return robot, WholeBody(robot)


def random_leg_configurations(robot: RobotModel, body: WholeBody, side: Side, rng, m: int):
    """Random configurations with the leg inside its limits and the sampling bounds."""
    index = robot.leg_q[side]
    low, high = LEG_SAMPLING[body.ik[side].orders]
    lower = np.maximum(robot.model.lowerPositionLimit[index], low)
    upper = np.minimum(robot.model.upperPositionLimit[index], high)
    qs = []
    for _ in range(m):
        q = robot.neutral()
        q[:3] = rng.normal(size=3)
        q[3:7] = pin.Quaternion(pin.exp3(rng.normal(size=3) * 0.4)).coeffs()
        q[index] = rng.uniform(lower, upper)
        qs.append(q)
    return np.array(qs)


@pytest.mark.parametrize("which", ["jvrc1", "talos-like"])
@pytest.mark.parametrize("side", list(Side))
def test_leg_ik_round_trip_through_pinocchio_forward_kinematics(robot, body, talos_like, which, side) -> None:
    """JVRC-1 (hip pitch-roll-yaw, ankle roll-pitch) and a leg built like TALOS's (hip
    yaw-roll-pitch, ankle pitch-roll): the structure is read from the URDF's axes."""
    if which == "talos-like":
        robot, body = talos_like
    rng = np.random.default_rng(7 if side is Side.LEFT else 8)
    qs = random_leg_configurations(robot, body, side, rng, 300)
    frame = robot.model.getFrameId(robot.description.ankle_frames[side])
    p_pelvis, R_pelvis, p_ankle, R_ankle = [], [], [], []
    for q in qs:
        pin.framesForwardKinematics(robot.model, robot.data, q)
        p_pelvis.append(robot.data.oMi[1].translation.copy())
        R_pelvis.append(robot.data.oMi[1].rotation.copy())
        p_ankle.append(robot.data.oMf[frame].translation.copy())
        R_ankle.append(robot.data.oMf[frame].rotation.copy())
    solution = body.ik[side].solve(*map(np.array, (p_pelvis, R_pelvis, p_ankle, R_ankle)))
    assert not solution.clamped.any()
    # forward kinematics of the solution lands the ankle where asked
    for k, q in enumerate(qs):
        q2 = q.copy()
        q2[robot.leg_q[side]] = solution.q[k]
        pin.framesForwardKinematics(robot.model, robot.data, q2)
        placement = robot.data.oMf[frame]
        assert np.abs(placement.translation - p_ankle[k]).max() < 1e-9
        assert np.abs(pin.log3(placement.rotation.T @ R_ankle[k])).max() < 1e-9
    np.testing.assert_allclose(solution.q, qs[:, robot.leg_q[side]], atol=1e-9)


def test_a_leg_the_ik_cannot_solve_is_refused_with_what_was_found(tmp_path) -> None:
    axes = ("1 0 0", "0 1 0", "0 0 1", "0 1 0", "0 1 0", "1 0 0")  # hip roll-pitch-yaw
    with pytest.raises(InputError, match="X-Y-Z-Y-Y-X"):
        RobotModel(write_talos_like(tmp_path, axes)).leg_geometry(Side.LEFT)


def test_leg_ik_reports_unreachable_and_limits(robot, body) -> None:
    eye = np.tile(np.eye(3), (3, 1, 1))
    pelvis = np.array([[0.0, 0.0, 0.8]] * 3)
    ankle = np.array(
        [[0.0, 0.096, 0.0], [0.0, 0.096, 0.40], [0.0, 0.7, 0.5]]
    )  # too far, fine, out to the side
    solution = body.ik[Side.LEFT].solve(pelvis, eye, ankle, eye)
    assert solution.clamped.tolist() == [True, False, True]
    index = robot.leg_q[Side.LEFT]
    lower, upper = robot.model.lowerPositionLimit[index], robot.model.upperPositionLimit[index]
    assert np.all(solution.q >= lower) and np.all(solution.q <= upper)
    assert np.isfinite(solution.q).all()


def test_sole_frames_sit_below_the_ankles(robot) -> None:
    q = robot.neutral()
    pin.framesForwardKinematics(robot.model, robot.data, q)
    for side in Side:
        ankle = robot.data.oMf[robot.model.getFrameId(robot.description.ankle_frames[side])].translation
        sole = robot.data.oMf[robot.sole_frame[side]].translation
        np.testing.assert_allclose(sole - ankle, robot.description.sole_offset, atol=1e-12)


def test_masses_and_com_agree_with_mujoco(robot) -> None:
    model = robot_spec(robot.description).compile()
    data = mujoco.MjData(model)
    assert robot.mass == pytest.approx(float(model.body_mass.sum()), rel=1e-12)
    assert robot.mass == pytest.approx(62.4, abs=0.05)
    rng = np.random.default_rng(5)
    q = robot.neutral()
    q[7:] = rng.uniform(-0.3, 0.3, size=robot.nq - 7)
    data.qpos[:] = to_mujoco_qpos(robot, model, q)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    com_mj = data.subtree_com[model.body(robot.description.base_frame).id]
    np.testing.assert_allclose(pin.centerOfMass(robot.model, robot.data, q), com_mj, atol=1e-12)


def _mujoco_joint_map(robot: RobotModel, model) -> tuple[np.ndarray, np.ndarray]:
    q_index, v_index = [], []
    for name in robot.joint_names:
        joint = model.joint(name)
        q_index.append(int(joint.qposadr[0]))
        v_index.append(int(joint.dofadr[0]))
    return np.array(q_index), np.array(v_index)


def to_mujoco_qpos(robot: RobotModel, model, q: np.ndarray) -> np.ndarray:
    """Pinocchio q (quaternion x, y, z, w) -> MuJoCo qpos (quaternion w, x, y, z), by joint name."""
    q_index, _ = _mujoco_joint_map(robot, model)
    qpos = np.zeros(model.nq)
    qpos[:3] = q[:3]
    qpos[3:7] = (q[6], q[3], q[4], q[5])
    qpos[q_index] = q[7:]
    return qpos


def test_multibody_zmp_agrees_with_mujoco_inverse_dynamics(robot, body) -> None:
    """The same whole-body motion, feet on the floor: ZMP from pinocchio's RNEA
    (through finite differences of a sampled trajectory) and from MuJoCo's mj_inverse."""
    T = 0.01
    t = T * np.arange(12)
    m = t.shape[0]
    base = np.column_stack([0.05 * np.sin(3 * t), 0.04 * np.sin(5 * t), 0.78 + 0.01 * np.sin(4 * t)])
    rpy = np.column_stack([0.05 * np.sin(2 * t), 0.1 * np.sin(3 * t), 0.2 * t])
    feet = np.zeros((m, 2, 4))
    feet[:, 0] = (0.0, 0.095, 0.0, 0.0)
    feet[:, 1] = (0.1, -0.095, 0.0, 0.1)
    feet[:, 1, 2] = 0.03 + 0.02 * np.sin(6 * t)  # the right foot in the air
    upper = np.tile(robot.description.nominal_upper_body(), (m, 1)) + 0.2 * np.sin(4 * t)[:, None]
    q = body.configurations(base, rpy, feet, upper).q
    v, a = body.finite_differences(q, T)
    zmp_pin = np.asarray(body.zmp(q, T))

    model = robot_spec(robot.description).compile()
    data = mujoco.MjData(model)
    _, v_index = _mujoco_joint_map(robot, model)
    for k in range(m - 2):
        qk, vk, ak = q[k + 1], v[k], a[k]
        data.qpos[:] = to_mujoco_qpos(robot, model, qk)
        R = pin.Quaternion(qk[3:7]).toRotationMatrix()
        w_local, v_local = vk[3:6], vk[:3]
        data.qvel[:3] = R @ v_local  # MuJoCo: linear velocity in the world frame
        data.qvel[3:6] = w_local  # angular velocity in the body frame
        data.qvel[v_index] = vk[6:]
        data.qacc[:3] = R @ (ak[:3] + np.cross(w_local, v_local))
        data.qacc[3:6] = ak[3:6]
        data.qacc[v_index] = ak[6:]
        mujoco.mj_inverse(model, data)
        force_world = data.qfrc_inverse[:3]
        torque_world = R @ data.qfrc_inverse[3:6] + np.cross(qk[:3], force_world)
        zmp_mj = np.array([-torque_world[1] / force_world[2], torque_world[0] / force_world[2]])
        np.testing.assert_allclose(zmp_pin[k], zmp_mj, atol=1e-6)
    assert np.ptp(zmp_pin[:, 0]) > 0.01  # the motion is dynamic enough to move the ZMP


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-6, 3e-5, 1e-3, 0.3, 2.0, 3.1])
def test_compiled_differences_are_pinocchios(robot, body, angle) -> None:
    """The compiled ``q(k+1) ⊖ q(k)`` against pinocchio's ``difference`` row by row: base
    rotations between samples of every size, on both sides of pinocchio's Taylor thresholds
    (0 to 3.1 rad), quaternions of either sign, the joints moved too; and the finite
    differences built on them."""
    from shortcycle.robot.whole_body import _free_flyer_differences

    assert robot.model.nq == robot.model.nv + 1  # the compiled path serves this model
    rng = np.random.default_rng(7)
    m = 40
    q = np.tile(robot.neutral(), (m, 1))
    q[:, :3] = rng.normal(size=(m, 3))
    q[:, 7:] += rng.normal(size=(m, robot.model.nq - 7))
    rotation = pin.exp3(rng.normal(size=3))
    for k in range(m):
        axis = rng.normal(size=3)
        step = pin.exp3(angle * axis / np.linalg.norm(axis))
        rotation = rotation @ step
        coeffs = pin.Quaternion(rotation).coeffs()  # x, y, z, w
        q[k, 3:7] = coeffs if k % 3 else -coeffs  # the same rotation, the other sign
    d = np.empty((m - 1, robot.model.nv))
    _free_flyer_differences(q, d)
    d_pin = np.array([pin.difference(robot.model, q[k], q[k + 1]) for k in range(m - 1)])
    # the same expression (on x86-64 the same digits); elsewhere its sums may round otherwise
    np.testing.assert_allclose(d, d_pin, rtol=0, atol=1e-13)
    T = 0.01
    v, a = body.finite_differences(q, T)
    np.testing.assert_array_equal(v, (d[:-1] + d[1:]) / (2 * T))
    np.testing.assert_array_equal(a, (d[1:] - d[:-1]) / (T * T))


def test_models_the_compiled_differences_cannot_serve_use_pinocchios() -> None:
    """A continuous joint (cos, sin: nq = nv + 1 on a fixed base, nq = nv + 2 after a free
    flyer) is differenced by pinocchio, not by the free flyer's kernel."""
    from shortcycle.robot.whole_body import _differences

    for root in (None, pin.JointModelFreeFlyer()):
        model = pin.Model()
        parent = 0
        if root is not None:
            parent = model.addJoint(0, root, pin.SE3.Identity(), "root")
            model.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
        wheel = model.addJoint(parent, pin.JointModelRUBZ(), pin.SE3.Identity(), "wheel")
        model.appendBodyToJoint(wheel, pin.Inertia.Random(), pin.SE3.Identity())
        bounds = -np.ones(model.nq), np.ones(model.nq)
        q = np.array([pin.randomConfiguration(model, *bounds) for _ in range(6)])
        q[:, -2:] = np.column_stack([np.cos(np.arange(6.0)), np.sin(np.arange(6.0))])
        d = np.array([pin.difference(model, q[k], q[k + 1]) for k in range(5)])
        v, _ = _differences(model, q, 0.01)
        np.testing.assert_allclose(v, (d[:-1] + d[1:]) / 0.02, rtol=0, atol=1e-12)


def test_configurations_put_pelvis_and_soles_where_asked(robot, body) -> None:
    """The configurations' base orientation is pinocchio's roll-pitch-yaw (quaternion x-y-z-w,
    w >= 0), and pinocchio's forward kinematics puts each sole at the asked (x, y, z, yaw)."""
    rng = np.random.default_rng(11)
    m = 60
    rpy = np.column_stack([rng.uniform(-0.2, 0.2, m), rng.uniform(-0.2, 0.2, m), rng.uniform(-3.0, 3.0, m)])
    base = np.column_stack([rng.normal(0.0, 0.3, (m, 2)), np.full(m, 0.75)])
    feet = np.empty((m, 2, 4))
    for k in range(m):
        R = pin.rpy.rpyToMatrix(*rpy[k])
        for i, y in enumerate((0.1, -0.1)):
            sole = base[k] + R @ np.array([rng.uniform(-0.1, 0.1), y, -0.68])
            feet[k, i] = [sole[0], sole[1], max(sole[2], 0.0), rpy[k, 2] + rng.uniform(-0.2, 0.2)]
    result = body.configurations(base, rpy, feet, np.zeros((m, len(robot.upper_q))))
    assert not result.clamped.any()
    offset = np.array(robot.description.sole_offset)
    for k, q in enumerate(result.q):
        assert q[6] >= 0.0
        np.testing.assert_allclose(
            pin.Quaternion(q[3:7]).toRotationMatrix(), pin.rpy.rpyToMatrix(*rpy[k]), atol=1e-12
        )
        pin.framesForwardKinematics(robot.model, robot.data, q)
        for i, side in enumerate((Side.LEFT, Side.RIGHT)):
            ankle = robot.data.oMf[robot.model.getFrameId(robot.description.ankle_frames[side])]
            sole = ankle.translation + ankle.rotation @ offset
            np.testing.assert_allclose(sole, feet[k, i, :3], atol=1e-9)
            np.testing.assert_allclose(
                ankle.rotation, pin.rpy.rpyToMatrix(0.0, 0.0, feet[k, i, 3]), atol=1e-9
            )

    # the same references read-only and strided (every other row of arrays twice as long):
    # the same configurations, bit for bit
    def spread(a):
        wide = np.repeat(a, 2, axis=0)[::2]
        wide.flags.writeable = False
        return wide

    rows = np.arange(m)
    upper = np.zeros((m, len(robot.upper_q)))
    again = body.configurations_at(
        spread(base)[:, :2], spread(base[:, 2]), spread(rpy), spread(feet), spread(upper), rows
    )
    np.testing.assert_array_equal(again.q, result.q)
    # rows of another integer type and a list of heights: converted, the same again
    pelvis_z = [float(z) for z in base[:, 2]]
    other = body.configurations_at(base[:, :2], pelvis_z, rpy, feet, upper, rows.astype(np.int32))
    np.testing.assert_array_equal(other.q, result.q)


@pytest.mark.parametrize("arms_move", [False, True])
def test_locking_still_joints_keeps_the_zmp_and_the_com(robot, body, arms_move) -> None:
    """The ZMP and CoM of a batch (computed on the model with its still joints locked) equal
    those of the full model: RNEA and centerOfMass on every joint, velocities by pinocchio's
    difference."""
    rng = np.random.default_rng(5)
    m, T = 12, 0.01
    q = np.tile(robot.neutral(), (m + 2, 1))
    q[:, 2] = 0.75
    t = T * np.arange(m + 2)
    legs = np.concatenate([robot.leg_q[Side.LEFT], robot.leg_q[Side.RIGHT]])
    q[:, legs] = 0.3 * np.sin(4.0 * t[:, None] + rng.uniform(0, 3, legs.shape[0]))
    q[:, robot.upper_q] = rng.uniform(-0.3, 0.3, len(robot.upper_q))
    if arms_move:
        q[:, robot.upper_q[:5]] += 0.5 * t[:, None]
    model, data = robot.model, robot.model.createData()
    d = np.array([pin.difference(model, q[k], q[k + 1]) for k in range(m + 1)])
    v, a = (d[:-1] + d[1:]) / (2 * T), (d[1:] - d[:-1]) / T**2
    expected = []
    for k in range(m):
        tau = pin.rnea(model, data, q[k + 1], v[k], a[k])[:6]
        R = pin.Quaternion(q[k + 1, 3:7]).toRotationMatrix()
        f = R @ tau[:3]
        n = R @ tau[3:] + np.cross(q[k + 1, :3], f)
        expected.append([-n[1] / f[2], n[0] / f[2]])
    np.testing.assert_allclose(body.zmp(q, T), expected, atol=1e-9)
    com = [pin.centerOfMass(model, data, qk, False) for qk in q]
    np.testing.assert_allclose(body.coms(q), com, atol=1e-12)


def test_the_model_locked_over_references_serves_every_batch_of_them(robot, body) -> None:
    """:meth:`WholeBody.still_model` locks what holds over all the upper-body references; any
    batch of configurations built from rows of them gets the full model's CoM."""
    rng = np.random.default_rng(9)
    m = 20
    upper = np.tile(rng.uniform(-0.3, 0.3, len(robot.upper_q)), (m, 1))
    upper[:, 3] += np.linspace(0.0, 0.4, m)  # one joint moves
    q = np.tile(robot.neutral(), (m, 1))
    q[:, robot.upper_q] = upper
    legs = np.concatenate([robot.leg_q[Side.LEFT], robot.leg_q[Side.RIGHT]])
    q[:, legs] = rng.uniform(-0.3, 0.3, (m, legs.shape[0]))
    locked = body.still_model(upper, q[0])
    assert locked.model.nq == robot.model.nq - len(robot.upper_q) + 1  # all but the moving one
    data = robot.model.createData()
    for rows in ([0], [3, 4], list(range(m))):  # single rows are still everywhere, yet valid
        expected = [pin.centerOfMass(robot.model, data, qk, False) for qk in q[rows]]
        np.testing.assert_allclose(body.coms(q[rows], locked), expected, atol=1e-12)


def test_kernel_inputs_are_passed_through_only_when_plain() -> None:
    """``plain``: a C-contiguous, writable float64 array goes to a kernel as it is; a
    read-only, F-ordered (``q[:, index]`` is), strided or integer one is copied into one."""
    from shortcycle.kernel_arrays import plain

    a = np.arange(12.0).reshape(3, 4)
    assert plain(a) is a
    frozen = a.copy()
    frozen.setflags(write=False)
    taken = a[:, [0, 2]]  # advanced indexing gives an F-ordered array
    assert not taken.flags.c_contiguous
    for other in (frozen, taken, a[:, ::2], np.arange(12).reshape(3, 4), [[1.0, 2.0]]):
        out = plain(other)
        assert out is not other and out.dtype == np.float64
        assert out.flags.c_contiguous and out.flags.writeable
        np.testing.assert_array_equal(out, np.asarray(other, dtype=float))
    assert plain(np.arange(3), np.int64).dtype == np.int64


def test_a_kernel_fed_through_plain_is_compiled_once(robot) -> None:
    """The point of ``plain``: configurations F-ordered, read-only or C-ordered reach the
    differences' kernel as one array type, one compiled signature."""
    from shortcycle.robot.whole_body import _differences, _free_flyer_differences

    q = np.tile(robot.neutral(), (5, 1))
    frozen = q.copy()
    frozen.setflags(write=False)
    for batch in (q, np.asfortranarray(q), frozen, q[:, np.arange(robot.model.nq)]):
        _differences(robot.model, batch, 0.01)
    assert len(_free_flyer_differences.signatures) == 1


def _stride(body: WholeBody, reach_x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Configurations with the pelvis at (0, 0) at the robot's pelvis height and level, the
    right sole under its hip and the left one on the floor ``reach_x`` [m] ahead, each row
    one stride."""
    m = reach_x.shape[0]
    pelvis_z, hip_y = body.robot.description.pelvis_height, 0.5 * body.robot.description.hip_width
    feet = np.zeros((m, 2, 4))
    feet[:, 0, 0], feet[:, 0, 1], feet[:, 1, 1] = reach_x, hip_y, -hip_y
    result = body.configurations_at(
        np.zeros((m, 2)),
        np.full(m, pelvis_z),
        np.zeros((m, 3)),
        feet,
        np.zeros((m, len(body.robot.upper_q))),
        np.arange(m),
        lower=True,
    )
    return result.q, feet


def test_the_pelvis_comes_down_where_a_leg_would_stretch(robot, body) -> None:
    """A stride the legs take at the pelvis height asked leaves the pelvis there; a longer one
    lowers it until the knee keeps the robot file's bend beyond the stretched leg, the sole
    still where asked (pinocchio's forward kinematics, independent of the IK's geometry)."""
    from shortcycle.robot.leg_ik import MAX_PELVIS_DROP, PELVIS_BLEND

    knee = robot.model.names.tolist().index("L_KNEE")
    stretched = body.ik[Side.LEFT].stretched_knee
    height = robot.description.pelvis_height
    q, feet = _stride(body, np.array([0.15, 0.3, 0.38, 0.45]))
    assert q[0, 2] == height  # JVRC-1 walks with its knees bent 0.67 rad or more (README)
    offset = np.array(robot.description.sole_offset)
    for k in range(1, 4):
        assert height - MAX_PELVIS_DROP < q[k, 2] < q[k - 1, 2]
        angle = q[k, robot.model.joints[knee].idx_q]
        np.testing.assert_allclose(angle, stretched + robot.description.knee_margin, atol=1e-9)
        pin.framesForwardKinematics(robot.model, robot.data, q[k])
        ankle = robot.data.oMf[robot.model.getFrameId(robot.description.ankle_frames[Side.LEFT])]
        np.testing.assert_allclose(ankle.translation + ankle.rotation @ offset, feet[k, 0, :3], atol=1e-9)
    # continuous with its slope: along strides 0.1 mm apart the height's slope changes by
    # at most (dg/dx)² dx / (2 PELVIS_BLEND) per stride in the blend (g: the drop the reach
    # needs; its slope dg/dx is below 1 here), where a drop of max(0, g) would turn by
    # dg/dx (about 0.4) from one stride to the next
    dx = 1e-4
    z = _stride(body, np.arange(0.15, 0.35, dx))[0][:, 2]
    slope = np.diff(z) / dx
    assert slope.min() < -0.3  # it does come down
    assert np.abs(np.diff(slope)).max() <= dx / (2.0 * PELVIS_BLEND) + 1e-6


def test_the_zmp_is_trusted_where_the_knees_are_bent_and_the_floor_carries_the_robot(robot, body) -> None:
    """A robot held in a walking pose and moved straight down with acceleration a: the floor
    carries m (g - a) (analytic), so the ZMP is trusted at a = 0.5 g and not at 0.8 g; the
    same pose with one knee within half the margin of the stretched leg is not trusted, at
    that sample and its two neighbours, and the ZMP reported is :meth:`zmp`'s."""
    from shortcycle.robot.whole_body import LEAST_FLOOR_FORCE

    q0 = _stride(body, np.array([0.1]))[0][0]
    T, m = 0.01, 9
    g = float(np.linalg.norm(robot.model.gravity.linear))
    for share, trusted_expected in ((0.5, True), (0.8, False)):
        q = np.tile(q0, (m + 2, 1))
        q[:, 2] -= 0.5 * share * g * (T * np.arange(m + 2)) ** 2
        zmp, trusted = body.trusted_zmp(q, T)
        assert trusted.all() == trusted_expected and trusted.any() == trusted_expected
        assert (1.0 - share > LEAST_FLOOR_FORCE) == trusted_expected  # the bound between them
        np.testing.assert_array_equal(zmp, body.zmp(q, T))
    # one knee within half the margin at sample 5 of a pose held still for a long period
    # (T = 1 s: the knee's jump then asks the floor for nearly the weight alone, measured
    # within 0.1 %), so that only the knees' rule can refuse it
    slow = 1.0
    q = np.tile(q0, (m + 2, 1))
    knee = robot.leg_q[Side.RIGHT][3]
    q[5, knee] = body.ik[Side.RIGHT].stretched_knee + 0.4 * robot.description.knee_margin
    _, trusted = body.trusted_zmp(q, slow)
    fz = body.base_wrench(q[1:-1], *_velocities(body, q, slow))[:, 2]
    assert fz.min() > 0.9 * robot.mass * g  # the floor carries the robot at every sample
    assert np.flatnonzero(~trusted).tolist() == [3, 4, 5]  # samples 4..6 of q: inner rows 3..5


def _velocities(body: WholeBody, q: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Central-difference velocities and accelerations of the inner samples of ``q`` (pinocchio's
    ``difference``, independent of the compiled one)."""
    model = body.robot.model
    d = np.array([pin.difference(model, q[k], q[k + 1]) for k in range(q.shape[0] - 1)])
    return (d[:-1] + d[1:]) / (2.0 * T), (d[1:] - d[:-1]) / (T * T)
