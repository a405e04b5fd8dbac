"""The torque feed-forward (``robot/feedforward.py``, ``contact_torques``) against an
independent route to the joint torques: MuJoCo's inverse dynamics on the simulated
scene, with MuJoCo's own Jacobians at the sole sites.

Why this route. ``contact_torques`` is pinocchio's RNEA with the floor wrench taken off
through pinocchio's frame Jacobians. MuJoCo builds its model from the URDF on its own
(``simulation/scene.py``), runs its own recursive inverse dynamics (``mj_inverse``) in its
own coordinates (free-joint linear velocity in the world frame, quaternion w first) and
has its own site Jacobians: nothing of the pinocchio computation is shared but the URDF.
MuJoCo's contacts cannot give the wrench here: in inverse mode its soft contacts turn
the constraint acceleration into a force, and a sole resting on the floor (no
penetration, no acceleration) yields none. So the contacts are switched off and the floor
wrench is found from MuJoCo's numbers: the free-joint rows of ``qfrc_inverse`` are what
the floor must supply, ``J_bᵀ F``. In single support ``J_b`` (6 x 6) is invertible, the
wrench unique, and the joint torques ``qfrc_j - J_jᵀ F`` are the only right answer. In
double support the split between the feet is a choice; there the test checks that the
torques and *some* pair of sole wrenches realise the motion in MuJoCo's dynamics, that
the pair is the documented one (least ``Σ |F_i|² / w_i``), and that it is a wrench
real soles can exert.

The scene is changed in two ways, both to compare the same model: the rotor inertia
(``armature``, 0.1 kg m² on the legs) that the scene adds for the simulation is set to
zero, as the URDF and so the feed-forward have none; and the constraints (contacts,
joint limits) are disabled. The scene has no joint damping, springs or friction loss
(checked below), so ``qfrc_inverse`` is ``M q̈ + c(q, q̇)`` alone.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from helpers import forward_command
from shortcycle.footsteps.footstep import Side
from shortcycle.generation.generator import PatternGenerator
from shortcycle.robot.feedforward import contact_torques
from shortcycle.robot.robot_file import JVRC1
from shortcycle.simulation.scene import SOLE_SITE, SceneParameters, build_scene

T = 0.01  # pattern sampling period [s]

#: Agreement of two exact inverse-dynamics computations of the same URDF [N m]. Both run
#: in double precision on inertias parsed from the same decimal text; measured 2e-14 N m on
#: torques up to 70 N m. 1e-6 N m is 8 orders above that round-off and 3 orders below
#: the smallest model error that would matter: 1 g misplaced by 0.1 m under gravity is
#: 1e-3 N m. A wrong sign, frame or lever arm in the contact mapping is tens of N m (the
#: torques without the contact term differ by 75 N m).
TORQUE_TOLERANCE = 1e-6
#: Same for the generalized-force residual of the double-support check [N, N m].
FORCE_TOLERANCE = 1e-6


@pytest.fixture(scope="module")
def walk(table):
    """Configurations of four forward steps from the generator (public API), pinocchio order."""
    gen = PatternGenerator(table=table)
    gen.submit(forward_command(4))
    segments = [gen.cycle() for _ in range(200)]  # 4 s: start, 4 steps
    base = np.vstack([s.base_pose for s in segments])  # x, y, z, qw, qx, qy, qz
    q = np.column_stack([base[:, :3], base[:, 4:7], base[:, 3:4], np.vstack([s.joints for s in segments])])
    return {
        "robot": gen.robot_model,
        "q": q,
        "t": np.concatenate([s.t for s in segments]),
        "phase": sum((s.phase for s in segments), ()),
        "feet": np.vstack([s.feet for s in segments]),
        "zmp_ref": np.vstack([s.zmp_ref for s in segments]),
    }


class MujocoInverse:
    """MuJoCo's inverse dynamics of the scene without contacts and rotor inertia."""

    def __init__(self, robot) -> None:
        model = build_scene(JVRC1, SceneParameters())
        assert not model.dof_damping.any() and not model.dof_frictionloss.any()
        assert not model.jnt_stiffness.any()
        model.dof_armature[:] = 0.0
        model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
        self.model, self.data = model, mujoco.MjData(model)
        names = robot.joint_names
        self.qadr = np.array([model.joint(n).qposadr[0] for n in names])
        self.vadr = np.array([model.joint(n).dofadr[0] for n in names])
        self.site = {side: model.site(SOLE_SITE[side]).id for side in Side}

    def __call__(self, q, v, a) -> tuple[np.ndarray, dict[Side, np.ndarray]]:
        """Generalized forces (MuJoCo coordinates) for pinocchio's (q, v, a), and the sole
        Jacobians [linear; angular] in the world frame, shape (6, nv)."""
        d = self.data
        R = pin.Quaternion(q[3:7]).toRotationMatrix()
        d.qpos[:3], d.qpos[3:7], d.qpos[self.qadr] = q[:3], [q[6], q[3], q[4], q[5]], q[7:]
        # pinocchio: base twist in the base frame, a its derivative; MuJoCo: the linear
        # velocity in the world frame, the angular one in the body frame
        omega, v_lin = v[3:6], v[:3]
        d.qvel[:3], d.qvel[3:6], d.qvel[self.vadr] = R @ v_lin, omega, v[6:]
        d.qacc[:3] = R @ (a[:3] + np.cross(omega, v_lin))  # d/dt (R v_lin)
        d.qacc[3:6], d.qacc[self.vadr] = a[3:6], a[6:]
        mujoco.mj_inverse(self.model, d)
        jacobians = {}
        for side, site in self.site.items():
            jp, jr = np.zeros((3, self.model.nv)), np.zeros((3, self.model.nv))
            mujoco.mj_jacSite(self.model, d, jp, jr, site)
            jacobians[side] = np.vstack([jp, jr])
        return d.qfrc_inverse.copy(), jacobians


def velocity_acceleration(robot, q, k):
    """Central differences at sample k (the inputs of the feed-forward, as the closed loop takes them)."""
    back = pin.difference(robot.model, q[k - 1], q[k])
    ahead = pin.difference(robot.model, q[k], q[k + 1])
    return (back + ahead) / (2 * T), (ahead - back) / T**2


def zmp_shares(feet, zmp) -> dict[Side, float]:
    """Share of the left foot from where the reference ZMP lies between the sole centres
    (clipped to [0.05, 0.95] as the closed loop does, so no foot on the floor is unloaded)."""
    left, right = feet[0, :2], feet[1, :2]
    axis = left - right
    s = float(np.clip(np.dot(zmp - right, axis) / np.dot(axis, axis), 0.05, 0.95))
    return {Side.LEFT: s, Side.RIGHT: 1.0 - s}


def test_single_support_torques_are_mujocos_inverse_dynamics(walk) -> None:
    robot, q, phase = walk["robot"], walk["q"], walk["phase"]
    inverse = MujocoInverse(robot)
    samples = [k for k in range(1, len(q) - 1, 3) if phase[k] in ("LS", "RS")]
    assert len(samples) > 30  # both single supports of four steps, swing included
    worst, largest = 0.0, 0.0
    for k in samples:
        support = Side.LEFT if phase[k] == "LS" else Side.RIGHT
        v, a = velocity_acceleration(robot, q, k)
        tau = contact_torques(robot, q[k], v, a, {support: 1.0, support.other: 0.0})
        qfrc, J = inverse(q[k], v, a)
        F = np.linalg.solve(J[support][:, :6].T, qfrc[:6])  # the one floor wrench on the support sole
        expected = qfrc[inverse.vadr] - J[support][:, inverse.vadr].T @ F
        worst = max(worst, float(np.abs(tau - expected).max()))
        largest = max(largest, float(np.abs(expected).max()))
        assert F[2] > 0.0  # the floor pushes up
    assert largest > 30.0  # the comparison is on loaded legs, not on zeros
    assert worst <= TORQUE_TOLERANCE


def test_double_support_torques_balance_with_two_sole_wrenches_of_the_stated_split(walk) -> None:
    robot, q, phase = walk["robot"], walk["q"], walk["phase"]
    inverse = MujocoInverse(robot)
    hx, hy = JVRC1.sole_half_size
    friction = SceneParameters().friction
    samples = [k for k in range(1, len(q) - 1, 2) if phase[k] == "DS"]
    assert len(samples) > 60  # the start and the double supports between the steps
    for k in samples:
        assert np.all(walk["feet"][k, :, 2] <= 1e-9)  # both soles on the floor
        weights = zmp_shares(walk["feet"][k], walk["zmp_ref"][k])
        v, a = velocity_acceleration(robot, q, k)
        tau = contact_torques(robot, q[k], v, a, weights)
        qfrc, J = inverse(q[k], v, a)
        # (1) the torques and one wrench per sole realise the motion: the rest of MuJoCo's
        # generalized force lies in the range of the two sole Jacobians (12 unknowns, 50 rows)
        rest = qfrc.copy()
        rest[inverse.vadr] -= tau
        Jc = np.vstack([J[Side.LEFT], J[Side.RIGHT]])
        F, *_ = np.linalg.lstsq(Jc.T, rest, rcond=None)
        assert np.abs(Jc.T @ F - rest).max() <= FORCE_TOLERANCE
        # (2) the split is the one of least Σ |F_i|² / w_i: F_i = w_i J_b,i μ with one μ
        F_left, F_right = F[:6], F[6:]
        mu = np.linalg.solve(J[Side.LEFT][:, :6], F_left / weights[Side.LEFT])
        np.testing.assert_allclose(
            F_right, weights[Side.RIGHT] * J[Side.RIGHT][:, :6] @ mu, rtol=0, atol=FORCE_TOLERANCE
        )
        # (3) soles can exert it: pushing, the centre of pressure on the sole plate, within
        # the friction cone of the scene (sole frames are yawed with the feet; these steps
        # are straight, yaw 0)
        for side, wrench in ((Side.LEFT, F_left), (Side.RIGHT, F_right)):
            f, m = wrench[:3], wrench[3:]
            assert abs(walk["feet"][k, 0 if side is Side.LEFT else 1, 3]) < 1e-9
            assert f[2] > 0.0
            cop = np.array([-m[1], m[0]]) / f[2]  # about the sole centre
            assert abs(cop[0]) <= hx and abs(cop[1]) <= hy
            assert np.hypot(f[0], f[1]) <= friction * f[2]


def test_two_threads_computing_torques_at_once_get_each_their_own(walk) -> None:
    """The real-time thread worker prepares playbacks while the loop may continue the plan
    itself: the feed-forward's calls on a pinocchio data must not interleave. With the
    interpreter switching threads every microsecond, two threads computing the torques of two
    configurations get exactly what each gets alone."""
    import sys
    import threading

    robot, q = walk["robot"], walk["q"]
    cases = []
    for k in (20, 60):
        v, a = velocity_acceleration(robot, q, k)
        weights = {Side.LEFT: 0.5, Side.RIGHT: 0.5}
        cases.append((q[k], v, a, weights, contact_torques(robot, q[k], v, a, weights)))
    wrong = [0, 0]

    def compute(i: int) -> None:
        qk, v, a, weights, alone = cases[i]
        for _ in range(300):
            if not np.array_equal(contact_torques(robot, qk, v, a, weights), alone):
                wrong[i] += 1

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        other = threading.Thread(target=compute, args=(1,))
        other.start()
        compute(0)
        other.join()
    finally:
        sys.setswitchinterval(interval)
    assert wrong == [0, 0]
