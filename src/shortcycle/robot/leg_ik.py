"""Analytic inverse kinematics of a 6-DoF leg: a spherical hip, pitch-roll-yaw from the
pelvis (JVRC-1) or yaw-roll-pitch (TALOS), a knee pitch, an ankle roll-pitch (JVRC-1)
or pitch-roll (TALOS), with offsets at the knee and the ankle. The structure is read
from the URDF's joint axes (:meth:`RobotModel.leg_geometry`).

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
  With the ankle pitch first, ``R_a = R_t Ry(knee) Ry(pitch) Rx(roll)`` and
  ``-r = Rx(-roll) Ry(-pitch) v``: the roll turns (y, z) of ``-r`` into the
  sagittal plane, where the pitch turns ``v`` onto it.
* ``R_t = R_a (the ankle's rotations)ᵀ Ry(-knee)`` gives the hip angles, as
  ``Ry(hp) Rx(hr) Rz(hy)`` (pitch first) or ``Rz(hy) Rx(hr) Ry(hp)`` (yaw first).

The solution is compiled (numba): :func:`leg_angles` solves one leg, :class:`LegIK` a
batch of samples, :func:`fill_configurations` whole-body configurations (the base pose
and both legs) for a batch of torso positions and references.

Unreachable poses are never returned silently: a sole too far from the hip
gets the leg stretched as far as it goes along the hip-ankle line (too close: the knee
folded as far as the geometry allows, then clipped to its limit, the other joints not
solved again for it: the pose is then far from the one asked), angles beyond the joint
limits are clipped to them,
and either case sets the sample's flag in :class:`LegSolution.clamped`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache, cached_property
from typing import Any

import numpy as np
from numba import njit, types
from numpy.typing import NDArray

from shortcycle.kernel_arrays import plain

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LegSolution:
    """Joint angles of one leg for a batch of samples.

    Attributes:
        q: The six angles from hip to ankle in the leg's joint order (as ``leg_q``) [rad],
            shape (m, 6).
        clamped: True where the pose was out of reach or beyond a joint limit, shape (m,).
    """

    q: Array
    clamped: NDArray[np.bool_]


@dataclass(frozen=True)
class LegIK:
    """Analytic IK of one leg.

    Attributes:
        hip: Hip centre in the pelvis frame [m], shape (3,).
        d1: Knee joint in the thigh (hip) frame [m].
        d2: Ankle joint in the shank (knee) frame [m].
        lower: Lower joint limits [rad], shape (6,).
        upper: Upper joint limits [rad], shape (6,).
        orders: The hip's and the ankle's axis orders (indices in ``HIP_ORDERS`` and
            ``ANKLE_ORDERS`` of :mod:`shortcycle.robot.model`); JVRC-1's (0, 0) by default.
    """

    hip: Array
    d1: Array
    d2: Array
    lower: Array
    upper: Array
    orders: tuple[int, int] = (0, 0)

    @cached_property
    def order_codes(self) -> NDArray[np.int64]:
        """:attr:`orders` as the kernels take them."""
        return np.array(self.orders, dtype=np.int64)

    @property
    def stretched_knee(self) -> float:
        """φ, the knee angle of the longest leg [rad] (0.163 on JVRC-1: its offsets); the IK's
        knees are never below it."""
        return float(self.constants[5])

    def reach_sq(self, margin: float) -> float:
        """The squared hip-to-ankle distance with the knee bent ``margin`` [rad] beyond
        :attr:`stretched_knee` [m²]: ``|d1|² + |d2|² + 2 ρ cos(margin)`` (:func:`leg_angles`)."""
        rho, d_sq = self.constants[4], self.constants[6]
        return float(d_sq + 2.0 * rho * math.cos(margin))

    @cached_property
    def constants(self) -> Array:
        """The leg's offsets and knee constants as :func:`leg_angles` takes them."""
        return knee_constants(self.d1, self.d2)

    def solve(self, p_pelvis: Array, R_pelvis: Array, p_ankle: Array, R_ankle: Array) -> LegSolution:
        """Leg angles that put the ankle at ``(p_ankle, R_ankle)`` for the pelvis at ``(p_pelvis, R_pelvis)``.

        Args:
            p_pelvis: Pelvis positions, world [m], shape (m, 3).
            R_pelvis: Pelvis orientations, world, shape (m, 3, 3).
            p_ankle: Ankle joint positions, world [m], shape (m, 3).
            R_ankle: Ankle (sole) orientations, world, shape (m, 3, 3).
        """
        m = p_pelvis.shape[0]
        q = np.empty((m, 6))
        clamped = np.zeros(m, dtype=np.bool_)
        poses = (plain(x) for x in (p_pelvis, R_pelvis, p_ankle, R_ankle))
        leg = (plain(x) for x in (self.hip, self.lower, self.upper))
        _solve_rows(*poses, *leg, self.constants, self.order_codes, q, clamped)
        return LegSolution(q=q, clamped=clamped)


def knee_constants(d1: Array, d2: Array) -> Array:
    """``(a1, c1, a2, c2, ρ, φ, |d1|² + |d2|², cos φ, sin φ)``: the x and z of the knee offset ``d1`` and the
    ankle offset ``d2`` [m], and the constants of ``|v|² = |d1|² + |d2|² + 2 ρ cos(knee - φ)``."""
    a1, c1, a2, c2 = float(d1[0]), float(d1[2]), float(d2[0]), float(d2[2])
    A, S = a1 * a2 + c1 * c2, a1 * c2 - a2 * c1
    d_sq = float(np.dot(d1, d1) + np.dot(d2, d2))
    phi = math.atan2(S, A)
    return np.array([a1, c1, a2, c2, math.hypot(A, S), phi, d_sq, math.cos(phi), math.sin(phi)])


@njit(cache=True)
def _solve_rows(p_pelvis, R_pelvis, p_ankle, R_ankle, hip, lower, upper, constants, orders, q, clamped):
    """:func:`leg_angles` for every row."""
    for i in range(p_pelvis.shape[0]):
        pelvis, ankle = (p_pelvis[i], R_pelvis[i]), (p_ankle[i], R_ankle[i])
        clamped[i] = leg_angles(*pelvis, *ankle, hip, lower, upper, constants, orders, q[i])


@njit(cache=True)
def leg_angles(p_pelvis, R_pelvis, p_ankle, R_ankle, hip, lower, upper, constants, orders, out):
    """The six angles of one leg (module doc) into ``out``; True if the pose was out of reach
    or beyond a joint limit (then clamped).

    Args:
        p_pelvis, R_pelvis: Pelvis position [m] (3,) and orientation (3, 3), world.
        p_ankle, R_ankle: Ankle joint position [m] (3,) and orientation (3, 3), world.
        hip: Hip centre in the pelvis frame [m], (3,).
        lower, upper: Joint limits [rad], (6,).
        constants: :func:`knee_constants` of the leg.
        orders: The hip's and the ankle's axis orders, (2,) (:class:`LegIK`).
        out: The six angles from hip to ankle [rad], (6,), written: hip pitch, roll, yaw
            (order 0) or yaw, roll, pitch (1); knee; ankle roll, pitch (0) or pitch, roll (1).
    """
    a1, c1, a2, c2, rho, phi, d_sq = (
        constants[0],
        constants[1],
        constants[2],
        constants[3],
        constants[4],
        constants[5],
        constants[6],
    )
    cos_phi, sin_phi = constants[7], constants[8]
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
    x = min(max(cos_arg, -1.0), 1.0)
    knee = phi + math.acos(x)
    # cos and sin of the knee, the roll and the pitch from their arguments (no more trigonometry)
    root = math.sqrt(1.0 - x * x)
    c, s = cos_phi * x - sin_phi * root, sin_phi * x + cos_phi * root
    vx = a1 * c - c1 * s + a2
    vz = a1 * s + c1 * c + c2
    if out_of_reach:  # stretch along the hip-ankle line: w scaled to the reachable length
        scale = math.sqrt(vx * vx + vz * vz) / math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        w0, w1, w2 = w0 * scale, w1 * scale, w2 * scale
    if orders[1] == 0:  # ankle roll then pitch (JVRC-1): w = Ry(-pitch) Rx(-roll) v
        sin_roll = w1 / vz
        out_of_reach = out_of_reach or abs(sin_roll) > 1.0
        sin_roll = min(max(sin_roll, -1.0), 1.0)
        cos_roll = math.sqrt(1.0 - sin_roll * sin_roll)
        ux, uz = vx, cos_roll * vz
        Y, X = ux * w2 - uz * w0, ux * w0 + uz * w2  # Ry(-pitch) takes (ux, uz) to (w0, w2)
    else:  # ankle pitch then roll (TALOS): w = Rx(-roll) Ry(-pitch) v
        uz = math.copysign(math.sqrt(w1 * w1 + w2 * w2), w2)
        sin_roll, cos_roll = (w1 / uz, w2 / uz) if uz != 0.0 else (0.0, 1.0)
        Y, X = vx * uz - vz * w0, vx * w0 + vz * uz  # Ry(-pitch) takes (vx, vz) to (w0, uz)
    roll = math.atan2(sin_roll, cos_roll)
    pitch = math.atan2(Y, X)
    r = math.sqrt(X * X + Y * Y)
    cos_pitch, sin_pitch = (X / r, Y / r) if r > 0.0 else (1.0, 0.0)
    # the thigh in the pelvis frame, R_pelvisᵀ R_ankle (ankle rotations)ᵀ Ry(-knee)
    R = _pelvis_ankle(R_pelvis, R_ankle)
    if orders[1] == 0:
        R = _times_rx(_times_ry(R, cos_pitch, -sin_pitch), cos_roll, -sin_roll)
    else:
        R = _times_ry(_times_rx(R, cos_roll, -sin_roll), cos_pitch, -sin_pitch)
    R = _times_ry(R, c, -s)
    if orders[0] == 0:  # Ry(pitch) Rx(roll) Rz(yaw) (JVRC-1)
        out[0] = math.atan2(R[2], R[8])
        out[1] = math.asin(min(max(-R[5], -1.0), 1.0))
        out[2] = math.atan2(R[3], R[4])
    else:  # Rz(yaw) Rx(roll) Ry(pitch) (TALOS)
        out[0] = math.atan2(-R[1], R[4])
        out[1] = math.asin(min(max(R[7], -1.0), 1.0))
        out[2] = math.atan2(-R[6], R[8])
    out[3] = knee
    out[4], out[5] = (roll, pitch) if orders[1] == 0 else (pitch, roll)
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


@njit(cache=True)
def _quaternion_rpy(roll, pitch, yaw):
    """Quaternion (x, y, z, w) of ``Rz(yaw) Ry(pitch) Rx(roll)``, w >= 0."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    w = cr * cp * cy + sr * sp * sy
    sign = -1.0 if w < 0.0 else 1.0
    return (
        sign * (sr * cp * cy - cr * sp * sy),
        sign * (cr * sp * cy + sr * cp * sy),
        sign * (cr * cp * sy - sr * sp * cy),
        sign * w,
    )


#: Where the drop of :func:`_pelvis_drop` blends in [m]: for ``g`` (the drop the reach needs,
#: negative while within it) within this of 0 the drop is ``(g + PELVIS_BLEND)² / (4
#: PELVIS_BLEND)``, so that the pelvis height and its velocity stay continuous where one leg
#: decides the drop (a kink would be a step of acceleration, which the multibody ZMP sees);
#: from ``g = PELVIS_BLEND`` on, exactly ``g``. 5 mm of reach is 0.08 to 0.11 rad of JVRC-1's
#: knee there.
PELVIS_BLEND = 0.005

#: The most the pelvis comes down for the legs' reach [m]; a foot still beyond it is clamped
#: (:func:`leg_angles`). A tenth of a metre: more than the README's walks, pushes and slopes
#: took (24 mm at most, measured; a JVRC-1 with its pelvis at 0.87 m instead of 0.82, 44 mm),
#: and within what the other knee folds.
MAX_PELVIS_DROP = 0.1


@njit(cache=True)
def _pelvis_drop(base, R_pelvis, ankles, hip, reach_sq):
    """How far to lower the pelvis [m] so that each leg's hip-to-ankle distance is at most
    ``sqrt(reach_sq[side])`` [m]: with ``g``, over the legs, the largest ``dz - sqrt(reach² -
    dx² - dy²)`` (the hip above the ankle by dz, apart from it by dx, dy horizontally), 0
    while ``g <= -PELVIS_BLEND``, ``g`` from ``g >= PELVIS_BLEND`` on, blended in between
    (:data:`PELVIS_BLEND`); at most :data:`MAX_PELVIS_DROP` (a foot beyond the reach
    horizontally asks for it). The height's velocity is continuous where one leg decides the
    drop; where both legs need one and the larger changes leg, and at the cap, it turns
    (strides of about 0.35 m with the pelvis between the feet, on JVRC-1): those samples'
    knees then come near the stretched leg, whose ZMP is not trusted
    (:meth:`shortcycle.robot.whole_body.WholeBody.trusted_zmp`).

    Args:
        base: Pelvis position, world [m], (3,).
        R_pelvis: Pelvis orientation, world, (3, 3).
        ankles: Ankle joint positions per side (left, right), world [m], (2, 3).
        hip: Hip centres in the pelvis frame per side [m], (2, 3).
        reach_sq: Squared reach per side [m²], (2,).
    """
    g = -math.inf
    for side in range(2):
        h0, h1, h2 = hip[side, 0], hip[side, 1], hip[side, 2]
        dx = base[0] + R_pelvis[0, 0] * h0 + R_pelvis[0, 1] * h1 + R_pelvis[0, 2] * h2 - ankles[side, 0]
        dy = base[1] + R_pelvis[1, 0] * h0 + R_pelvis[1, 1] * h1 + R_pelvis[1, 2] * h2 - ankles[side, 1]
        dz = base[2] + R_pelvis[2, 0] * h0 + R_pelvis[2, 1] * h1 + R_pelvis[2, 2] * h2 - ankles[side, 2]
        rest = reach_sq[side] - dx * dx - dy * dy
        g = max(g, dz - math.sqrt(rest) if rest > 0.0 else MAX_PELVIS_DROP)
    if g <= -PELVIS_BLEND:
        return 0.0
    drop = g if g >= PELVIS_BLEND else (g + PELVIS_BLEND) ** 2 / (4.0 * PELVIS_BLEND)
    return min(drop, MAX_PELVIS_DROP)


def _read(dtype: Any, ndim: int) -> Any:
    """numba's type of an input array: any layout, read-only or not (numba converts to it)."""
    return types.Array(dtype, ndim, "A", readonly=True)


#: :func:`fill_configurations`' one signature: its inputs in any layout, writable or not,
#: go to one compiled function (without it, numba compiled one per layout it met, 4 s each).
_FILL_SIGNATURE = types.void(
    *(_read(types.float64, n) for n in (2, 1, 2, 3, 2)),  # pelvis_xy .. upper
    _read(types.int64, 1),  # rows
    _read(types.float64, 1),  # neutral
    _read(types.int64, 1),  # upper_q
    *(_read(types.float64, n) for n in (1, 2, 2, 2, 1, 1)),  # sole_offset .. constants, reach_sq
    types.boolean,  # lower
    _read(types.int64, 1),  # orders
    _read(types.int64, 2),  # leg_q
    types.Array(types.float64, 2, "C"),  # q, written
    types.Array(types.boolean, 1, "C"),  # clamped, written
)


def fill_configurations(*args: Any) -> None:
    """:func:`_fill_configurations`, compiled for :data:`_FILL_SIGNATURE` at the first call
    (at import, numba would compile it for every command, ``--help`` too, on a fresh
    install: 4 s)."""
    _fill_kernel()(*args)


@cache
def _fill_kernel() -> Any:
    """The compiled :func:`_fill_configurations` (from numba's cache after the first run)."""
    return njit(_FILL_SIGNATURE, cache=True)(_fill_configurations)


def _fill_configurations(
    pelvis_xy,
    pelvis_z,
    rpy,
    feet,
    upper,
    rows,
    neutral,
    upper_q,
    sole_offset,
    hip,
    lower_limit,
    upper_limit,
    constants,
    reach_sq,
    lower,
    orders,
    leg_q,
    q,
    clamped,
):
    """Whole-body configurations (pinocchio order, base quaternion x-y-z-w) into ``q`` (m, nq),
    and ``clamped[k]`` set where a leg was, for :meth:`WholeBody.configurations_at`.

    Configuration ``k`` has the pelvis at ``(pelvis_xy[k], pelvis_z[k])`` [m] with the references
    of sample ``rows[k]``: pelvis roll-pitch-yaw ``rpy`` (``Rz Ry Rx``) [rad], soles ``feet``
    (x, y, z, yaw) per side [m, rad], upper-body angles ``upper`` at the indices ``upper_q`` of
    q; the other joints at ``neutral``; legs 0 left, 1 right, their angles at ``leg_q[side]``
    from :func:`leg_angles` (one leg's ``hip``, limits and the shared ``constants``); the
    ankle is ``sole_offset`` [m] above the sole, in the sole frame. With ``lower``, the pelvis
    comes down from ``pelvis_z[k]`` where a leg would reach farther than
    ``sqrt(reach_sq[side])`` [m] (:func:`_pelvis_drop`; the pattern's heights are the
    nominal ones, so that a configuration rebuilt from a pattern's pelvis, already lowered,
    is not lowered twice). Kept in this module with
    :func:`leg_angles`: numba's cache of a compiled function does not follow calls into
    other files.
    """
    R_pelvis, R_sole, angles = np.empty((3, 3)), np.zeros((3, 3)), np.empty(6)
    base, ankles, yaws = np.empty(3), np.empty((2, 3)), np.empty((2, 2))  # per side: (cos, sin)
    R_sole[2, 2] = 1.0
    for k in range(q.shape[0]):
        r = rows[k]
        cr, sr = math.cos(rpy[r, 0]), math.sin(rpy[r, 0])
        cp, sp = math.cos(rpy[r, 1]), math.sin(rpy[r, 1])
        cy, sy = math.cos(rpy[r, 2]), math.sin(rpy[r, 2])
        R = R_pelvis  # Rz(yaw) Ry(pitch) Rx(roll)
        R[0, 0], R[0, 1], R[0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
        R[1, 0], R[1, 1], R[1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
        R[2, 0], R[2, 1], R[2, 2] = -sp, cp * sr, cp * cr
        # element by element: a slice assignment compiles numba's shape-error messages, which
        # took 9 of the 10.6 s this function's first compilation took (measured)
        for j in range(neutral.shape[0]):
            q[k, j] = neutral[j]
        for side in range(2):
            c, s = math.cos(feet[r, side, 3]), math.sin(feet[r, side, 3])
            yaws[side, 0], yaws[side, 1] = c, s
            ankles[side, 0] = feet[r, side, 0] - (c * sole_offset[0] - s * sole_offset[1])
            ankles[side, 1] = feet[r, side, 1] - (s * sole_offset[0] + c * sole_offset[1])
            ankles[side, 2] = feet[r, side, 2] - sole_offset[2]
        base[0], base[1], base[2] = pelvis_xy[k, 0], pelvis_xy[k, 1], pelvis_z[k]
        if lower:
            base[2] -= _pelvis_drop(base, R, ankles, hip, reach_sq)
        q[k, 0], q[k, 1], q[k, 2] = base[0], base[1], base[2]
        q[k, 3], q[k, 4], q[k, 5], q[k, 6] = _quaternion_rpy(rpy[r, 0], rpy[r, 1], rpy[r, 2])
        for j in range(upper_q.shape[0]):
            q[k, upper_q[j]] = upper[r, j]
        for side in range(2):
            c, s = yaws[side, 0], yaws[side, 1]
            R_sole[0, 0], R_sole[0, 1], R_sole[1, 0], R_sole[1, 1] = c, -s, s, c
            limits = (lower_limit[side], upper_limit[side])
            if leg_angles(
                base, R_pelvis, ankles[side], R_sole, hip[side], *limits, constants, orders, angles
            ):
                clamped[k] = True
            for j in range(6):
                q[k, leg_q[side, j]] = angles[j]
