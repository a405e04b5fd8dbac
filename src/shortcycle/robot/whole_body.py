"""Whole-body motion of the pattern: configurations from torso, feet and upper
body through the leg IK, the CoM (eq. 9), and the multibody ZMP by inverse
dynamics (Fig. 3 (f), (i))."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numba import njit
from numpy.typing import NDArray

from shortcycle.exceptions import InputError
from shortcycle.footsteps.footstep import Side
from shortcycle.kernel_arrays import plain
from shortcycle.robot.leg_ik import LegIK, fill_configurations
from shortcycle.robot.model import RobotModel
from shortcycle.robot.still_joints import LockedModel, StillJoints

Array = NDArray[np.float64]

#: The least floor force, as a share of the robot's weight, at which :meth:`WholeBody.trusted_zmp`
#: trusts a sample's multibody ZMP: 0.3 of the weight is far below what a walk asks (its
#: vertical accelerations are a few tenths of g) and far above the zero where the ZMP is
#: undefined.
LEAST_FLOOR_FORCE = 0.3


@dataclass(frozen=True)
class Configurations:
    """Whole-body configurations for a batch of samples.

    Attributes:
        q: Pinocchio configurations (base position, base quaternion x-y-z-w,
            joints), shape (m, nq).
        clamped: True where a leg was out of reach or at a joint limit, shape (m,).
    """

    q: Array
    clamped: NDArray[np.bool_]


class WholeBody:
    """Kinematics and dynamics of the pattern on the robot model.

    Args:
        robot: The pinocchio robot model.
        threads: Threads for the batched inverse dynamics (pinocchio's rneaInParallel);
            default 1. Measured on two cores: a cycle of the forward walk takes 2.7-4.1 ms
            median with one thread and 3.3-3.9 ms with two on an idle machine (run-to-run
            noise), but 2.9 against 16 ms when another process keeps a core busy (the threads
            wait for each other): campaigns run processes side by side, a robot runs its loop.
    """

    def __init__(self, robot: RobotModel, threads: int | None = None) -> None:
        self.robot = robot
        model = robot.model
        self.ik: dict[Side, LegIK] = {}
        for side in Side:
            leg = robot.leg_geometry(side)
            index = robot.leg_q[side]
            lower, upper = model.lowerPositionLimit[index].copy(), model.upperPositionLimit[index].copy()
            self.ik[side] = LegIK(
                leg.hip, leg.knee, leg.ankle, lower, upper, (leg.hip_order, leg.ankle_order)
            )
        left, right = self.ik[Side.LEFT], self.ik[Side.RIGHT]
        if not (np.allclose(left.d1, right.d1) and np.allclose(left.d2, right.d2)):
            raise InputError("robot", "the two legs must have the same knee and ankle offsets")
        if left.orders != right.orders:
            raise InputError("robot", "the two legs must have their joints in the same order")
        # both legs in the configuration kernel: rows 0 left, 1 right (their offsets and joint
        # orders, checked equal above, from the left leg)
        self._hips = np.stack([left.hip, right.hip])
        self._lower = np.stack([left.lower, right.lower])
        self._upper = np.stack([left.upper, right.upper])
        self.sole_offset = np.array(robot.description.sole_offset)
        #: Per leg, the squared hip-to-ankle distance at the least knee bend of the robot
        #: file's ``knee_margin`` beyond the stretched leg [m²]: the pattern's pelvis comes
        #: down where a leg would reach farther (:func:`~shortcycle.robot.leg_ik.fill_configurations`).
        margin = robot.description.knee_margin
        self.reach_sq = np.array([self.ik[side].reach_sq(margin) for side in (Side.LEFT, Side.RIGHT)])
        weight = robot.mass * float(np.linalg.norm(model.gravity.linear))  # [N]
        self._least_fz = LEAST_FLOOR_FORCE * weight
        # :meth:`trusted_zmp`'s knees: their q columns, and the angle each must exceed [rad]
        # (half the margin beyond the stretched leg; a clamped leg is at φ: never trusted)
        legs = (Side.LEFT, Side.RIGHT)
        self._knee_q = np.array([robot.leg_q[side][3] for side in legs], dtype=np.int64)
        self._least_knee = np.array([self.ik[side].stretched_knee + 0.5 * margin for side in legs])
        self.threads = max(1, threads if threads is not None else 1)
        self._still = StillJoints(model, tuple(robot.description.upper_body_joints), self.threads)
        self._neutral = robot.neutral()
        self._upper_q = np.asarray(robot.upper_q, dtype=np.int64)
        self._leg_q = np.array([robot.leg_q[Side.LEFT], robot.leg_q[Side.RIGHT]], dtype=np.int64)

    def configurations(
        self, base_position: Array, base_rpy: Array, feet: Array, upper: Array
    ) -> Configurations:
        """Configurations realising a torso pose, sole poses and upper-body angles.

        Args:
            base_position: Pelvis position, world [m], shape (m, 3).
            base_rpy: Pelvis roll, pitch, yaw [rad], shape (m, 3) (``Rz Ry Rx``).
            feet: Sole (x, y, z, yaw) per side (left, right), world [m, rad], shape (m, 2, 4).
            upper: Upper-body joint angles in the description's order [rad], shape (m, n_upper).
        """
        m = base_position.shape[0]
        position = np.ascontiguousarray(base_position, dtype=np.float64)
        rpy, soles, angles = (np.ascontiguousarray(x, dtype=np.float64) for x in (base_rpy, feet, upper))
        heights = position[:, 2].copy()
        return self.configurations_at(position[:, :2], heights, rpy, soles, angles, np.arange(m))

    def configurations_at(
        self,
        pelvis_xy: Array,
        pelvis_z: Array,
        rpy: Array,
        feet: Array,
        upper: Array,
        rows: NDArray[np.int_],
        lower: bool = False,
    ) -> Configurations:
        """:meth:`configurations` with the pelvis at ``pelvis_xy`` (m, 2) and heights ``pelvis_z``
        (m,) [m], and the references of sample ``rows[k]`` (rows of ``rpy``, ``feet``,
        ``upper``, shapes as in :meth:`configurations`) for configuration k. Float64 arrays
        and int64 ``rows`` go to the compiled kernel as they are, read-only and strided ones
        too; other dtypes and sequences are converted first. With ``lower``, ``pelvis_z`` are
        the pattern's nominal heights and the pelvis comes down where a leg would stretch
        beyond :attr:`reach_sq` (the robot file's ``knee_margin``); without, the pelvis is
        where asked (a configuration rebuilt from a pattern's pelvis, already lowered)."""
        m = pelvis_xy.shape[0]
        q = np.empty((m, self.robot.nq))
        clamped = np.zeros(m, dtype=np.bool_)
        floats = (np.asarray(a, dtype=np.float64) for a in (pelvis_xy, pelvis_z, rpy, feet, upper))
        fill_configurations(
            *floats,
            np.asarray(rows, dtype=np.int64),
            self._neutral,
            self._upper_q,
            self.sole_offset,
            self._hips,
            self._lower,
            self._upper,
            self.ik[Side.LEFT].constants,
            self.reach_sq,
            lower,
            self.ik[Side.LEFT].order_codes,
            self._leg_q,
            q,
            clamped,
        )
        return Configurations(q=q, clamped=clamped)

    def still_model(self, upper: Array, q_reference: Array) -> LockedModel:
        """The model with the upper-body joints locked that hold their angle over ``upper``
        (m, n_upper; description order), for the batches of configurations whose upper-body
        angles are rows of ``upper``; ``q_reference`` (nq,) has those of its first row."""
        return self._still.for_angles(upper, q_reference)

    def coms(self, q: Array, locked: LockedModel | None = None) -> Array:
        """Centre of mass, world [m], of each configuration of ``q`` (m, nq), shape (m, 3) (eq. 9);
        on ``locked`` if given (:meth:`still_model`), else on the model with the joints still
        over ``q`` locked (the same CoM, sooner)."""
        if locked is None:
            locked = self._still.for_batch(q)
        model, data, com = locked.model, locked.data, pin.centerOfMass
        rows = q.take(locked.q_index, axis=1)  # C-ordered: each row goes to pinocchio uncopied
        return np.array([com(model, data, row, False) for row in rows]).reshape(-1, 3)

    def com_per_pelvis_shift(self, q: Array, e: float = 1e-3) -> Array:
        """How far the CoM moves per metre the pelvis moves with the soles and the upper-body
        joints still, in x and y, at configuration ``q`` (the legs solved again), shape (2,)
        [m/m]: the legs below the pelvis move less than it (JVRC-1: about 0.8)."""
        model, data = self.robot.model, self.robot.data
        pin.framesForwardKinematics(model, data, q)
        feet = np.empty((3, 2, 4))
        for k, side in enumerate(Side):
            sole = data.oMf[self.robot.sole_frame[side]]
            feet[:, k] = (*sole.translation, math.atan2(sole.rotation[1, 0], sole.rotation[0, 0]))
        rpy = pin.rpy.matrixToRpy(pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix())  # q: x, y, z, w
        base = q[:3] + np.array([[0.0, 0.0, 0.0], [e, 0.0, 0.0], [0.0, e, 0.0]])
        upper = np.tile(q[self.robot.upper_q], (3, 1))
        c = self.coms(self.configurations(base, np.tile(rpy, (3, 1)), feet, upper).q)
        return np.array([(c[1, 0] - c[0, 0]) / e, (c[2, 1] - c[0, 1]) / e])

    def com(self, q: Array) -> Array:
        """Centre of mass, world [m], of configuration ``q`` (eq. 9)."""
        return np.asarray(pin.centerOfMass(self.robot.model, self.robot.data, q, False)).copy()

    def finite_differences(self, q: Array, T: float) -> tuple[Array, Array]:
        """Velocities and accelerations at the inner samples of a trajectory.

        ``v(k) = (d(k-1) + d(k)) / 2T`` and ``a(k) = (d(k) - d(k-1)) / T²`` with
        ``d(k) = q(k+1) ⊖ q(k)`` (pinocchio ``difference``: base twist in the base frame).

        Args:
            q: Configurations at samples 0..m+1, every T, shape (m + 2, nq).
            T: Sampling period [s].

        Returns:
            ``v`` and ``a`` at samples 1..m, each shape (m, nv).
        """
        return _differences(self.robot.model, q, T)

    def base_wrench(self, q: Array, v: Array, a: Array) -> Array:
        """Wrench the floor must apply for the motion, at the world origin, world frame.

        From inverse dynamics (RNEA): the free-flyer torque is the external
        wrench on the base, in the base frame at the base origin.

        Returns:
            (fx, fy, fz, nx, ny, nz) [N, N m] per sample, shape (m, 6).
        """
        locked = self._still.for_batch(q, v, a)
        kept = locked.q_index, locked.v_index
        return self._wrench(locked, q.take(kept[0], axis=1), v.take(kept[1], axis=1), a.take(kept[1], axis=1))

    def _wrench(self, locked: LockedModel, q: Array, v: Array, a: Array) -> Array:
        """:meth:`base_wrench` on a locked model, ``q``, ``v``, ``a`` in its coordinates."""
        m = q.shape[0]
        tau = np.zeros((locked.model.nv, m), order="F")
        pin.rneaInParallel(
            self.threads,
            locked.pool,
            np.asfortranarray(q.T),
            np.asfortranarray(v.T),
            np.asfortranarray(a.T),
            tau,
        )
        wrench = np.empty((m, 6))
        _world_wrench(plain(q), tau, wrench)
        return wrench

    def zmp(self, q: Array, T: float, locked: LockedModel | None = None) -> Array:
        """Multibody ZMP on the floor z = 0, world [m], at the inner samples of ``q``.

        Args:
            q: Configurations at samples 0..m+1, every T [s], shape (m + 2, nq).
            T: Sampling period [s].
            locked: The model to use (:meth:`still_model`); by default the one with the joints
                still over ``q`` locked.

        Returns:
            ZMP (x, y) at samples 1..m, shape (m, 2).
        """
        return zmp_from_wrench(self._inner_wrench(q, T, locked))

    def trusted_zmp(
        self, q: Array, T: float, locked: LockedModel | None = None
    ) -> tuple[Array, NDArray[np.bool_]]:
        """:meth:`zmp`, and at which of its samples it is the robot's (True): where the knees of
        the sample and of its two neighbours (the finite differences) are bent by at least
        half the robot file's ``knee_margin`` beyond the stretched leg, and the floor's normal
        force is at least :data:`LEAST_FLOOR_FORCE` of the weight.

        Near the stretched leg the knee turns fast for a small change of reach (the lowered
        pelvis keeps it at ``knee_margin`` up to its largest drop), and a motion that lets
        the floor carry less than that share of the weight divides the floor's moment by a
        small force: measured off by metres after pushes, where the robot could not follow
        such a motion either (the README's "Landing changes").
        """
        wrench = self._inner_wrench(q, T, locked)
        trusted = np.empty(q.shape[0] - 2, dtype=np.bool_)
        _trusted(plain(q), self._knee_q, self._least_knee, wrench, self._least_fz, trusted)
        return zmp_from_wrench(wrench), trusted

    def _inner_wrench(self, q: Array, T: float, locked: LockedModel | None) -> Array:
        """:meth:`base_wrench` of the inner samples of ``q`` (as :meth:`zmp`), by finite
        differences on the model ``locked`` (by default the joints still over ``q`` locked)."""
        if locked is None:  # the joints still over the batch: zero velocity there
            locked = self._still.for_batch(q)
        q_kept = q.take(locked.q_index, axis=1)  # C-contiguous (q[:, index] is not)
        v, a = _differences(locked.model, q_kept, T)
        return self._wrench(locked, q_kept[1:-1], v, a)


def _differences(model: pin.Model, q: Array, T: float) -> tuple[Array, Array]:
    """:meth:`WholeBody.finite_differences` on ``model``: compiled where its root is a free
    flyer and its other joints have nq = nv (the package's models: revolute and prismatic
    joints), pinocchio's ``difference`` row by row otherwise."""
    d = np.empty((q.shape[0] - 1, model.nv))
    if model.nq == model.nv + 1 and model.joints[1].shortname() == "JointModelFreeFlyer":
        _free_flyer_differences(plain(q), d)
    else:
        for k in range(q.shape[0] - 1):
            d[k] = pin.difference(model, q[k], q[k + 1])
    v = (d[:-1] + d[1:]) / (2.0 * T)
    a = (d[1:] - d[:-1]) / (T * T)
    return v, a


def zmp_from_wrench(wrench: Array) -> Array:
    """ZMP on the plane z = 0 of a floor wrench given at the world origin [m], shape (m, 2).

    The moment about p = (px, py, 0) is ``n - p x f``; its x and y parts vanish
    at ``px = -ny / fz``, ``py = nx / fz``.
    """
    fz = wrench[:, 2]
    zmp = np.empty((wrench.shape[0], 2))
    np.divide(wrench[:, 4], fz, out=zmp[:, 0])
    np.negative(zmp[:, 0], out=zmp[:, 0])
    np.divide(wrench[:, 3], fz, out=zmp[:, 1])
    return zmp


@njit(cache=True)
def _trusted(q, knee_q, least_knee, wrench, least_fz, trusted):
    """Into ``trusted[k]`` (m,): whether both knees (columns ``knee_q`` of ``q``, (m + 2, nq))
    exceed ``least_knee`` [rad] at rows k, k + 1 and k + 2 of ``q``, and the floor's normal
    force ``wrench[k, 2]`` [N] is at least ``least_fz`` (:meth:`WholeBody.trusted_zmp`)."""
    for k in range(trusted.shape[0]):
        ok = wrench[k, 2] >= least_fz
        for row in range(k, k + 3):
            for side in range(2):
                ok = ok and q[row, knee_q[side]] > least_knee[side]
        trusted[k] = ok


@njit(cache=True)
def _world_wrench(q, tau, wrench):
    """The free-flyer torques ``tau[:6, k]`` (base frame, at the base) as the wrench at the world
    origin in the world frame, into ``wrench[k]``; the base quaternion (x, y, z, w) of ``q[k]``."""
    for k in range(q.shape[0]):
        x, y, z, w = q[k, 3], q[k, 4], q[k, 5], q[k, 6]
        R = (
            1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w),
            2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w),
            2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y),
        )  # fmt: skip
        for i in range(3):
            wrench[k, i] = R[3 * i] * tau[0, k] + R[3 * i + 1] * tau[1, k] + R[3 * i + 2] * tau[2, k]
            wrench[k, 3 + i] = R[3 * i] * tau[3, k] + R[3 * i + 1] * tau[4, k] + R[3 * i + 2] * tau[5, k]
        fx, fy, fz = wrench[k, 0], wrench[k, 1], wrench[k, 2]
        px, py, pz = q[k, 0], q[k, 1], q[k, 2]
        wrench[k, 3] += py * fz - pz * fy  # + p x f: the moment moved to the origin
        wrench[k, 4] += pz * fx - px * fz
        wrench[k, 5] += px * fy - py * fx


_EPS = float(np.finfo(np.float64).eps)
_PRECISION_2, _PRECISION_3 = _EPS ** (1.0 / 3.0), _EPS**0.25  # pinocchio's TaylorSeriesExpansion


@njit(cache=True)
def _free_flyer_differences(q, d):
    """``d[k] = q[k+1] ⊖ q[k]``, the displacement from sample k to k + 1 [m, rad], for a free
    flyer (position [m], unit quaternion x, y, z, w) followed by joints with nq = nv:
    pinocchio's ``difference`` (SE(3): the twist ``log6(M_k⁻¹ M_k+1)``, linear then angular,
    in the base frame of k; its quaternion log3 and log6, their Taylor expansions and
    thresholds as pinocchio 3 and 4 have them: the same digits on x86-64), then the joints'
    ``q[k+1] - q[k]``."""
    eps = _EPS
    for k in range(q.shape[0] - 1):
        x0, y0, z0, w0 = -q[k, 3], -q[k, 4], -q[k, 5], q[k, 6]  # the conjugate of quaternion k
        x1, y1, z1, w1 = q[k + 1, 3], q[k + 1, 4], q[k + 1, 5], q[k + 1, 6]
        # r = conj(q_k) q_k+1, its sums grouped as Eigen's SSE2 product in pinocchio's x86-64 wheels
        rw = (w0 * w1 - y0 * y1) - (z0 * z1 + x0 * x1)
        rx = (w0 * x1 + y0 * z1) - (z0 * y1 - x0 * w1)
        ry = (w0 * y1 + y0 * w1) + (z0 * x1 - x0 * z1)
        rz = (w0 * z1 - y0 * x1) + (z0 * w1 + x0 * y1)
        px, py, pz = q[k + 1, 0] - q[k, 0], q[k + 1, 1] - q[k, 1], q[k + 1, 2] - q[k, 2]
        ux, uy, uz = y0 * pz - z0 * py, z0 * px - x0 * pz, x0 * py - y0 * px  # conj(q_k) p
        ux, uy, uz = ux + ux, uy + uy, uz + uz
        px, py, pz = (
            px + w0 * ux + (y0 * uz - z0 * uy),
            py + w0 * uy + (z0 * ux - x0 * uz),
            pz + w0 * uz + (x0 * uy - y0 * ux),
        )
        # log3 of r
        norm_squared = rx * rx + ry * ry + rz * rz
        norm = math.sqrt(norm_squared + eps * eps)
        sign = 1.0 if rw >= 0.0 else -1.0
        cw = sign * rw
        if norm_squared < _PRECISION_2:
            y_x = norm / cw
            theta = 2.0 * (1.0 - norm_squared / (cw * cw) / 3.0) * y_x
            th2_2 = theta * theta / 4.0
            inv_sinc = 2.0 * (1.0 + th2_2 / 6.0 + 7.0 / 360.0 * th2_2 * th2_2)
        else:
            theta_2 = math.atan2(norm, cw)
            theta = 2.0 * theta_2
            inv_sinc = theta / math.sin(theta_2)
        wx, wy, wz = inv_sinc * sign * rx, inv_sinc * sign * ry, inv_sinc * sign * rz
        # log6's linear part: p - w x p / 2 + beta w x (w x p)
        t2 = wx * wx + wy * wy + wz * wz
        if theta <= _PRECISION_3:
            beta = (1.0 / 3.0 - t2 / 4.0 / 45.0) / 4.0
        else:
            beta = 1.0 / t2 - cw / norm * 0.5 / theta
        cx, cy, cz = wy * pz - wz * py, wz * px - wx * pz, wx * py - wy * px
        d[k, 0] = px - 0.5 * cx + beta * (wy * cz - wz * cy)
        d[k, 1] = py - 0.5 * cy + beta * (wz * cx - wx * cz)
        d[k, 2] = pz - 0.5 * cz + beta * (wx * cy - wy * cx)
        d[k, 3], d[k, 4], d[k, 5] = wx, wy, wz
        for j in range(7, q.shape[1]):
            d[k, j - 1] = q[k + 1, j] - q[k, j]
