"""Analytic inverse kinematics of a 6-DoF leg: hip pitch-roll-yaw, knee pitch,
ankle roll-pitch (JVRC-1), with offsets at the knee and the ankle.

Derivation, with ``R_a`` the ankle (sole) orientation and ``R_t`` the thigh's,
``d1`` the knee offset in the thigh frame and ``d2`` the ankle offset in the
shank frame (both in the sagittal plane):

* ``p_ankle - p_hip = R_t (d1 + Ry(knee) d2)`` and
  ``R_a = R_t Ry(knee) Rx(roll) Ry(pitch)``, so the hip seen from the ankle,
  ``r = R_aᵀ (p_hip - p_ankle)``, satisfies ``-r = Ry(-pitch) Rx(-roll) v``
  with ``v = Ry(-knee) d1 + d2``.
* ``|v|² = |d1|² + |d2|² + 2 ρ cos(knee - φ)`` gives the knee; the branch
  ``knee >= φ`` (knee bent forwards) is taken. ``φ`` is the knee angle of the
  longest leg (0.163 rad on JVRC-1, because of the offsets).
* The y component of ``-r`` gives the ankle roll, the x-z plane the ankle pitch.
* ``R_t = R_a Ry(-pitch) Rx(-roll) Ry(-knee) = Ry(hp) Rx(hr) Rz(hy)`` gives
  the hip angles.

All functions work on arrays of samples at once.

Unreachable poses are never returned silently: a sole too far from the hip
gets the leg stretched as far as it goes along the hip-ankle line (too close:
bent to the knee limit), angles beyond the joint limits are clipped to them,
and either case sets the sample's flag in :class:`LegSolution.clamped`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from shortcycle.exceptions import InputError

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LegSolution:
    """Joint angles of one leg for a batch of samples.

    Attributes:
        q: Hip pitch, hip roll, hip yaw, knee, ankle roll, ankle pitch [rad], shape (m, 6).
        clamped: True where the pose was out of reach or beyond a joint limit, shape (m,).
    """

    q: Array
    clamped: NDArray[np.bool_]


@dataclass(frozen=True)
class LegIK:
    """Analytic IK of one leg.

    Attributes:
        hip: Hip centre in the pelvis frame [m], shape (3,); or (L, 3) for L legs
            with the same knee and ankle offsets solved as one batch.
        d1: Knee joint in the thigh (hip) frame [m].
        d2: Ankle joint in the shank (knee) frame [m].
        lower: Lower joint limits [rad], shape (6,) or (L, 6).
        upper: Upper joint limits [rad], shape (6,) or (L, 6).
    """

    hip: Array
    d1: Array
    d2: Array
    lower: Array
    upper: Array

    @cached_property
    def _knee_constants(self) -> tuple[float, float, float]:
        a1, c1 = float(self.d1[0]), float(self.d1[2])
        a2, c2 = float(self.d2[0]), float(self.d2[2])
        A = a1 * a2 + c1 * c2
        S = a1 * c2 - a2 * c1
        return float(np.hypot(A, S)), float(np.arctan2(S, A)), float(self.d1 @ self.d1 + self.d2 @ self.d2)

    def solve(
        self,
        p_pelvis: Array,
        R_pelvis: Array,
        p_ankle: Array,
        R_ankle: Array,
        rows_per_leg: int | None = None,
    ) -> LegSolution:
        """Leg angles that put the ankle at ``(p_ankle, R_ankle)`` for the pelvis at ``(p_pelvis, R_pelvis)``.

        Args:
            p_pelvis: Pelvis positions, world [m], shape (m, 3).
            R_pelvis: Pelvis orientations, world, shape (m, 3, 3).
            p_ankle: Ankle joint positions, world [m], shape (m, 3).
            R_ankle: Ankle (sole) orientations, world, shape (m, 3, 3).
            rows_per_leg: With L legs, the rows come as L blocks of this many
                rows, one block per leg.
        """
        rho, phi, d_sq = self._knee_constants
        hip, lower, upper = self.hip, self.lower, self.upper
        if hip.ndim == 2:
            if rows_per_leg is None:
                raise InputError("rows_per_leg", "is needed when solving several legs")
            hip, lower, upper = (np.repeat(x, rows_per_leg, axis=0) for x in (hip, lower, upper))
            p_hip = p_pelvis + (R_pelvis @ hip[:, :, None])[:, :, 0]
        else:
            p_hip = p_pelvis + R_pelvis @ hip
        R_ankle_T = R_ankle.transpose(0, 2, 1)
        r = (R_ankle_T @ (p_hip - p_ankle)[:, :, None])[:, :, 0]  # hip in the ankle frame
        w = -r
        cos_arg = ((r * r).sum(axis=1) - d_sq) / (2.0 * rho)
        out_of_reach = np.abs(cos_arg) > 1.0
        knee = phi + np.arccos(np.minimum(np.maximum(cos_arg, -1.0), 1.0))
        c, s = np.cos(knee), np.sin(knee)
        a1, c1 = self.d1[0], self.d1[2]
        vx = a1 * c - c1 * s + self.d2[0]
        vz = a1 * s + c1 * c + self.d2[2]
        if out_of_reach.any():  # stretch along the hip-ankle line: scale w to the reachable length
            length = np.sqrt(vx * vx + vz * vz)
            w = np.where(out_of_reach[:, None], w * (length / np.linalg.norm(w, axis=1))[:, None], w)
        sin_roll = w[:, 1] / vz
        out_of_reach |= np.abs(sin_roll) > 1.0
        roll = np.arcsin(np.minimum(np.maximum(sin_roll, -1.0), 1.0))
        ux, uz = vx, np.cos(roll) * vz
        pitch = np.arctan2(ux * w[:, 2] - uz * w[:, 0], ux * w[:, 0] + uz * w[:, 2])
        R_foot = R_pelvis.transpose(0, 2, 1) @ R_ankle  # ankle in the pelvis frame
        # by hand: 25 us for 146 rows; scipy Rotation.from_euler('YXY', ...).as_matrix() 147 us
        R_thigh = R_foot @ _ry(-pitch) @ _rx(-roll) @ _ry(-knee)
        # by hand: 6 us for 146 rows; scipy as_euler('YXZ') 92 us, pin.rpy.matrixToRpy loop 50 us
        hip_roll = np.arcsin(np.minimum(np.maximum(-R_thigh[:, 1, 2], -1.0), 1.0))
        hip_pitch = np.arctan2(R_thigh[:, 0, 2], R_thigh[:, 2, 2])
        hip_yaw = np.arctan2(R_thigh[:, 1, 0], R_thigh[:, 1, 1])
        q = np.stack([hip_pitch, hip_roll, hip_yaw, knee, roll, pitch], axis=1)
        clipped = np.minimum(np.maximum(q, lower), upper)
        clamped = out_of_reach | np.any(clipped != q, axis=1)
        return LegSolution(q=clipped, clamped=clamped)


def _rx(angle: Array) -> Array:
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros((angle.shape[0], 3, 3))
    R[:, 0, 0] = 1.0
    R[:, 1, 1], R[:, 1, 2], R[:, 2, 1], R[:, 2, 2] = c, -s, s, c
    return R


def _ry(angle: Array) -> Array:
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros((angle.shape[0], 3, 3))
    R[:, 1, 1] = 1.0
    R[:, 0, 0], R[:, 0, 2], R[:, 2, 0], R[:, 2, 2] = c, s, -s, c
    return R


def rotation_z(yaw: Array) -> Array:
    """Rotation matrices about z, shape (m, 3, 3)."""
    # by hand: 4 us for 146 rows; scipy Rotation.from_euler('z') 13 us, pin.rpy.rpyToMatrix loop 65 us
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros((yaw.shape[0], 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    return R


def rotation_rpy(roll: Array, pitch: Array, yaw: Array) -> Array:
    """Rotation matrices ``Rz(yaw) Ry(pitch) Rx(roll)`` (world from body), shape (m, 3, 3)."""
    # by hand: 12 us for 73 rows; scipy Rotation.from_euler('ZYX') 87 us, pin.rpy.rpyToMatrix loop 79 us
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    R = np.empty((roll.shape[0], 3, 3))
    R[:, 0, 0] = cy * cp
    R[:, 0, 1] = cy * sp * sr - sy * cr
    R[:, 0, 2] = cy * sp * cr + sy * sr
    R[:, 1, 0] = sy * cp
    R[:, 1, 1] = sy * sp * sr + cy * cr
    R[:, 1, 2] = sy * sp * cr - cy * sr
    R[:, 2, 0] = -sp
    R[:, 2, 1] = cp * sr
    R[:, 2, 2] = cp * cr
    return R
