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

The solution is compiled (numba): :func:`leg_angles` solves one leg, :class:`LegIK` a
batch of samples.

Unreachable poses are never returned silently: a sole too far from the hip
gets the leg stretched as far as it goes along the hip-ankle line (too close:
bent to the knee limit), angles beyond the joint limits are clipped to them,
and either case sets the sample's flag in :class:`LegSolution.clamped`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numba import njit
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
    def constants(self) -> Array:
        """The leg's offsets and knee constants as :func:`leg_angles` takes them."""
        return knee_constants(self.d1, self.d2)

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
        hip, lower, upper = (
            np.atleast_2d(np.asarray(x, dtype=np.float64)) for x in (self.hip, self.lower, self.upper)
        )
        if self.hip.ndim == 2 and rows_per_leg is None:
            raise InputError("rows_per_leg", "is needed when solving several legs")
        m = p_pelvis.shape[0]
        q = np.empty((m, 6))
        clamped = np.zeros(m, dtype=np.bool_)
        _solve_rows(
            *(np.ascontiguousarray(x, dtype=np.float64) for x in (p_pelvis, R_pelvis, p_ankle, R_ankle)),
            hip,
            lower,
            upper,
            m if rows_per_leg is None else rows_per_leg,
            self.constants,
            q,
            clamped,
        )
        return LegSolution(q=q, clamped=clamped)


def knee_constants(d1: Array, d2: Array) -> Array:
    """``(a1, c1, a2, c2, ρ, φ, |d1|² + |d2|²)``: the x and z of the knee offset ``d1`` and the
    ankle offset ``d2`` [m], and the constants of ``|v|² = |d1|² + |d2|² + 2 ρ cos(knee - φ)``."""
    a1, c1, a2, c2 = float(d1[0]), float(d1[2]), float(d2[0]), float(d2[2])
    A, S = a1 * a2 + c1 * c2, a1 * c2 - a2 * c1
    d_sq = float(np.dot(d1, d1) + np.dot(d2, d2))
    return np.array([a1, c1, a2, c2, math.hypot(A, S), math.atan2(S, A), d_sq])


@njit(cache=True)
def _solve_rows(p_pelvis, R_pelvis, p_ankle, R_ankle, hip, lower, upper, rows_per_leg, constants, q, clamped):
    """:func:`leg_angles` for every row; row ``i`` is of leg ``i // rows_per_leg``."""
    for i in range(p_pelvis.shape[0]):
        leg = i // rows_per_leg
        clamped[i] = leg_angles(
            p_pelvis[i],
            R_pelvis[i],
            p_ankle[i],
            R_ankle[i],
            hip[leg],
            lower[leg],
            upper[leg],
            constants,
            q[i],
        )


@njit(cache=True)
def leg_angles(p_pelvis, R_pelvis, p_ankle, R_ankle, hip, lower, upper, constants, out):
    """The six angles of one leg (module doc) into ``out``; True if the pose was out of reach
    or beyond a joint limit (then clamped).

    Args:
        p_pelvis, R_pelvis: Pelvis position [m] (3,) and orientation (3, 3), world.
        p_ankle, R_ankle: Ankle joint position [m] (3,) and orientation (3, 3), world.
        hip: Hip centre in the pelvis frame [m], (3,).
        lower, upper: Joint limits [rad], (6,).
        constants: :func:`knee_constants` of the leg.
        out: Hip pitch, hip roll, hip yaw, knee, ankle roll, ankle pitch [rad], (6,), written.
    """
    a1, c1, a2, c2, rho, phi, d_sq = constants
    # the hip seen from the ankle: r = R_aᵀ (p_hip - p_ankle), w = -r
    d0 = (
        p_pelvis[0] + R_pelvis[0, 0] * hip[0] + R_pelvis[0, 1] * hip[1] + R_pelvis[0, 2] * hip[2] - p_ankle[0]
    )
    d1 = (
        p_pelvis[1] + R_pelvis[1, 0] * hip[0] + R_pelvis[1, 1] * hip[1] + R_pelvis[1, 2] * hip[2] - p_ankle[1]
    )
    d2 = (
        p_pelvis[2] + R_pelvis[2, 0] * hip[0] + R_pelvis[2, 1] * hip[1] + R_pelvis[2, 2] * hip[2] - p_ankle[2]
    )
    w0 = -(R_ankle[0, 0] * d0 + R_ankle[1, 0] * d1 + R_ankle[2, 0] * d2)
    w1 = -(R_ankle[0, 1] * d0 + R_ankle[1, 1] * d1 + R_ankle[2, 1] * d2)
    w2 = -(R_ankle[0, 2] * d0 + R_ankle[1, 2] * d1 + R_ankle[2, 2] * d2)
    cos_arg = (w0 * w0 + w1 * w1 + w2 * w2 - d_sq) / (2.0 * rho)
    out_of_reach = abs(cos_arg) > 1.0
    knee = phi + math.acos(min(max(cos_arg, -1.0), 1.0))
    c, s = math.cos(knee), math.sin(knee)
    vx = a1 * c - c1 * s + a2
    vz = a1 * s + c1 * c + c2
    if out_of_reach:  # stretch along the hip-ankle line: w scaled to the reachable length
        scale = math.sqrt(vx * vx + vz * vz) / math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        w0, w1, w2 = w0 * scale, w1 * scale, w2 * scale
    sin_roll = w1 / vz
    out_of_reach = out_of_reach or abs(sin_roll) > 1.0
    roll = math.asin(min(max(sin_roll, -1.0), 1.0))
    cos_roll = math.cos(roll)
    ux, uz = vx, cos_roll * vz
    pitch = math.atan2(ux * w2 - uz * w0, ux * w0 + uz * w2)
    # R_thigh = R_pelvisᵀ R_ankle Ry(-pitch) Rx(-roll) Ry(-knee): the hip angles from it
    R = _times_ry(_pelvis_ankle(R_pelvis, R_ankle), math.cos(pitch), -math.sin(pitch))
    R = _times_ry(_times_rx(R, cos_roll, -math.sin(roll)), c, -s)
    out[0] = math.atan2(R[2], R[8])
    out[1] = math.asin(min(max(-R[5], -1.0), 1.0))
    out[2] = math.atan2(R[3], R[4])
    out[3], out[4], out[5] = knee, roll, pitch
    clipped = False
    for j in range(6):
        limited = min(max(out[j], lower[j]), upper[j])
        clipped = clipped or limited != out[j]
        out[j] = limited
    return out_of_reach or clipped


@njit(cache=True)
def _pelvis_ankle(R_pelvis, R_ankle):
    """``R_pelvisᵀ R_ankle`` as 9 numbers, row by row (scalar arithmetic: no array is
    allocated per sample)."""
    return (
        R_pelvis[0, 0] * R_ankle[0, 0] + R_pelvis[1, 0] * R_ankle[1, 0] + R_pelvis[2, 0] * R_ankle[2, 0],
        R_pelvis[0, 0] * R_ankle[0, 1] + R_pelvis[1, 0] * R_ankle[1, 1] + R_pelvis[2, 0] * R_ankle[2, 1],
        R_pelvis[0, 0] * R_ankle[0, 2] + R_pelvis[1, 0] * R_ankle[1, 2] + R_pelvis[2, 0] * R_ankle[2, 2],
        R_pelvis[0, 1] * R_ankle[0, 0] + R_pelvis[1, 1] * R_ankle[1, 0] + R_pelvis[2, 1] * R_ankle[2, 0],
        R_pelvis[0, 1] * R_ankle[0, 1] + R_pelvis[1, 1] * R_ankle[1, 1] + R_pelvis[2, 1] * R_ankle[2, 1],
        R_pelvis[0, 1] * R_ankle[0, 2] + R_pelvis[1, 1] * R_ankle[1, 2] + R_pelvis[2, 1] * R_ankle[2, 2],
        R_pelvis[0, 2] * R_ankle[0, 0] + R_pelvis[1, 2] * R_ankle[1, 0] + R_pelvis[2, 2] * R_ankle[2, 0],
        R_pelvis[0, 2] * R_ankle[0, 1] + R_pelvis[1, 2] * R_ankle[1, 1] + R_pelvis[2, 2] * R_ankle[2, 1],
        R_pelvis[0, 2] * R_ankle[0, 2] + R_pelvis[1, 2] * R_ankle[1, 2] + R_pelvis[2, 2] * R_ankle[2, 2],
    )


@njit(cache=True)
def _times_ry(m, c, s):
    """``M Ry(a)`` with ``c, s = cos a, sin a``, M as 9 numbers row by row."""
    return (
        m[0] * c - m[2] * s, m[1], m[0] * s + m[2] * c,
        m[3] * c - m[5] * s, m[4], m[3] * s + m[5] * c,
        m[6] * c - m[8] * s, m[7], m[6] * s + m[8] * c,
    )  # fmt: skip


@njit(cache=True)
def _times_rx(m, c, s):
    """``M Rx(a)`` with ``c, s = cos a, sin a``, M as 9 numbers row by row."""
    return (
        m[0], m[1] * c + m[2] * s, -m[1] * s + m[2] * c,
        m[3], m[4] * c + m[5] * s, -m[4] * s + m[5] * c,
        m[6], m[7] * c + m[8] * s, -m[7] * s + m[8] * c,
    )  # fmt: skip
