"""Whole-body motion of the pattern: configurations from torso, feet and upper
body through the leg IK, the CoM (eq. 9), and the multibody ZMP by inverse
dynamics (Fig. 3 (f), (i))."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from shortcycle.exceptions import InputError
from shortcycle.footsteps.footstep import Side
from shortcycle.robot.leg_ik import LegIK, rotation_rpy, rotation_z
from shortcycle.robot.model import RobotModel

Array = NDArray[np.float64]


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


def quaternion_from_rpy(roll: Array, pitch: Array, yaw: Array) -> Array:
    """Quaternions (x, y, z, w) of ``Rz(yaw) Ry(pitch) Rx(roll)``, shape (m, 4), w >= 0."""
    # by hand: 19 us for 73 rows; scipy from_euler('ZYX').as_quat(canonical=True) 82 us, pinocchio loop 158 us
    cr, sr = np.cos(0.5 * roll), np.sin(0.5 * roll)
    cp, sp = np.cos(0.5 * pitch), np.sin(0.5 * pitch)
    cy, sy = np.cos(0.5 * yaw), np.sin(0.5 * yaw)
    q = np.column_stack(
        [
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy,
        ]
    )
    return np.asarray(q * np.where(q[:, 3:4] < 0.0, -1.0, 1.0))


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
            hip, d1, d2 = robot.leg_geometry(side)
            index = robot.leg_q[side]
            self.ik[side] = LegIK(
                hip, d1, d2, model.lowerPositionLimit[index].copy(), model.upperPositionLimit[index].copy()
            )
        left, right = self.ik[Side.LEFT], self.ik[Side.RIGHT]
        if not (np.allclose(left.d1, right.d1) and np.allclose(left.d2, right.d2)):
            raise InputError("robot", "the two legs must have the same knee and ankle offsets")
        # both legs solved as one batch: rows 0..m-1 left, m..2m-1 right
        self._both = LegIK(
            np.stack([left.hip, right.hip]),
            left.d1,
            left.d2,
            np.stack([left.lower, right.lower]),
            np.stack([left.upper, right.upper]),
        )
        self.sole_offset = np.array(robot.description.sole_offset)
        self.threads = max(1, threads if threads is not None else 1)
        self._pool = pin.ModelPool(model, self.threads)
        self._neutral = robot.neutral()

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
        R_pelvis = rotation_rpy(base_rpy[:, 0], base_rpy[:, 1], base_rpy[:, 2])
        q = np.tile(self._neutral, (m, 1))
        q[:, :3] = base_position
        q[:, 3:7] = quaternion_from_rpy(base_rpy[:, 0], base_rpy[:, 1], base_rpy[:, 2])
        q[:, self.robot.upper_q] = upper
        soles = np.concatenate([feet[:, 0], feet[:, 1]])  # left rows, then right rows
        R_sole = rotation_z(soles[:, 3])
        p_ankle = soles[:, :3] - R_sole @ self.sole_offset
        solution = self._both.solve(
            np.concatenate([base_position, base_position]),
            np.concatenate([R_pelvis, R_pelvis]),
            p_ankle,
            R_sole,
            rows_per_leg=m,
        )
        q[:, self.robot.leg_q[Side.LEFT]] = solution.q[:m]
        q[:, self.robot.leg_q[Side.RIGHT]] = solution.q[m:]
        return Configurations(q=q, clamped=solution.clamped[:m] | solution.clamped[m:])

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
        model = self.robot.model
        d = np.empty((q.shape[0] - 1, model.nv))
        for k in range(q.shape[0] - 1):
            d[k] = pin.difference(model, q[k], q[k + 1])
        v = (d[:-1] + d[1:]) / (2.0 * T)
        a = (d[1:] - d[:-1]) / (T * T)
        return v, a

    def base_wrench(self, q: Array, v: Array, a: Array) -> Array:
        """Wrench the floor must apply for the motion, at the world origin, world frame.

        From inverse dynamics (RNEA): the free-flyer torque is the external
        wrench on the base, in the base frame at the base origin.

        Returns:
            (fx, fy, fz, nx, ny, nz) [N, N m] per sample, shape (m, 6).
        """
        m = q.shape[0]
        tau = np.zeros((self.robot.nv, m), order="F")
        pin.rneaInParallel(
            self.threads,
            self._pool,
            np.asfortranarray(q.T),
            np.asfortranarray(v.T),
            np.asfortranarray(a.T),
            tau,
        )
        local = tau[:6].T
        R = pin_rotations(q)
        f = np.einsum("mij,mj->mi", R, local[:, :3])
        n = np.einsum("mij,mj->mi", R, local[:, 3:]) + np.cross(q[:, :3], f)
        return np.column_stack([f, n])

    def zmp(self, q: Array, T: float) -> Array:
        """Multibody ZMP on the floor z = 0, world [m], at the inner samples of ``q``.

        Args:
            q: Configurations at samples 0..m+1, every T [s], shape (m + 2, nq).
            T: Sampling period [s].

        Returns:
            ZMP (x, y) at samples 1..m, shape (m, 2).
        """
        v, a = self.finite_differences(q, T)
        return zmp_from_wrench(self.base_wrench(q[1:-1], v, a))


def zmp_from_wrench(wrench: Array) -> Array:
    """ZMP on the plane z = 0 of a floor wrench given at the world origin [m], shape (m, 2).

    The moment about p = (px, py, 0) is ``n - p x f``; its x and y parts vanish
    at ``px = -ny / fz``, ``py = nx / fz``.
    """
    fz = wrench[:, 2]
    return np.column_stack([-wrench[:, 4] / fz, wrench[:, 3] / fz])


def pin_rotations(q: Array) -> Array:
    """Base rotation matrices from pinocchio configurations (quaternion x, y, z, w), shape (m, 3, 3)."""
    # scipy: 10 us for 73 rows, against 18 us for the products written out by hand
    return np.asarray(Rotation.from_quat(q[:, 3:7]).as_matrix())
