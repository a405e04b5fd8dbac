"""The sensor feedback of one 1 ms control period, compiled (numba).

Every period the closed loop estimates the pelvis orientation from the IMU
(:mod:`.attitude`), places the soles (:mod:`.soles`), follows the floor's inclination
(:mod:`.floor`), measures the ZMP (:mod:`.zmp`) and moves the torso correction of eq. (13)
(:mod:`.torso`). Those modules state the arithmetic and call its kernel here;
:func:`period_feedback` runs all of it in one call, on one vector of the period's
measurements and one vector of the estimates (layouts below), so that the loop pays one
call instead of some hundred small operations on Python floats and numpy arrays (measured,
walking forward on the 2-core Intel Xeon development machine: 46 us of the period's work in
Python, 3 us here with the gathering of its inputs).

All the kernels live in this file: numba's cache of a compiled function does not follow
calls into other files. Units: SI; vectors in the gravity frame (z up) unless named
otherwise; rotations as (3, 3) matrices; sole poses (x, y, yaw) [m, rad] in the plan's
frame.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

Array = NDArray[np.float64]

# The measurements of a period, one float vector (:func:`gather`).
#: Pelvis rate, pelvis frame [rad/s]; its specific force, pelvis frame [m/s²]; the
#: pattern's CoM acceleration, world frame [m/s²].
IN_GYRO, IN_ACC, IN_COM_ACC = slice(0, 3), slice(3, 6), slice(6, 9)
#: The planned soles (x, y, yaw) left then right; the ZMP reference (x, y) [m].
IN_FEET, IN_ZMP_REF = slice(9, 15), slice(15, 17)
#: Sole wrenches in each sole's frame, left then right: force [N], torque about the sole
#: frame origin [N m].
IN_FORCE, IN_TORQUE = slice(17, 23), slice(23, 29)
#: The left and right sole frames in the pelvis frame (4 x 4 homogeneous, row by row).
IN_LEFT, IN_RIGHT = slice(29, 45), slice(45, 61)
#: Time [s].
IN_T = 61
INPUTS = 62

# The estimates, one float vector updated in place (:func:`estimates`).
#: World from pelvis (3 x 3, row by row); the low-passed specific force (NaN before the
#: first reading); the floor's unit normal.
S_ROTATION, S_FORCE, S_NORMAL = slice(0, 9), slice(9, 12), slice(12, 15)
#: The torso correction ΔXh of eq. (13) [m]; the measured ZMP [m] (NaN: no foot loaded);
#: what the next period's command moves the torso by: the correction and the lean into the
#: floor's slope [m].
S_CORRECTION, S_ZMP, S_SHIFT = slice(15, 17), slice(17, 19), slice(19, 21)
STATES = 21

# The settings, one float vector (:func:`settings`).
(
    P_DT,
    P_LOW_PASS,
    P_G,
    P_K_P,
    P_TRUST,
    P_K_ALIGN,
    P_TRUST_ALIGN,
    P_ALIGN_TIME,
    P_FOLLOW,
    P_HALF_X,
    P_HALF_Y,
    P_INNER,
    P_LOADED,
    P_FLOOR_RATE,
    P_STILL,
    P_COS_STEEPEST,
    P_K1,
    P_LIMIT,
    P_COM_HEIGHT,
    P_COM_PER_PELVIS_X,
    P_COM_PER_PELVIS_Y,
) = range(21)
SETTINGS = 21


def estimates(rotation: Array) -> Array:
    """The estimates at the start: the pelvis orientation ``rotation`` (world from pelvis,
    (3, 3)), no accelerometer reading yet, a level floor, no correction, no ZMP."""
    s = np.zeros(STATES)
    s[S_ROTATION] = np.asarray(rotation, dtype=np.float64).ravel()
    s[S_FORCE] = math.nan
    s[S_NORMAL] = (0.0, 0.0, 1.0)
    s[S_ZMP] = math.nan
    return s


@njit(cache=True)
def exp3(wx: float, wy: float, wz: float, out: Array) -> None:
    """The rotation of the vector (wx, wy, wz) [rad] (Rodrigues), into ``out`` (3, 3):
    ``cos t I + (sin t / t) [w]x + ((1 - cos t) / t²) w wᵀ``, with ``1 - cos t`` as
    ``2 sin²(t / 2)`` (no cancellation at the small angles of a 1 ms period)."""
    t2 = wx * wx + wy * wy + wz * wz
    if t2 == 0.0:
        a, b, c = 1.0, 0.5, 1.0
    else:
        t = math.sqrt(t2)
        h = math.sin(0.5 * t)
        a, b, c = math.sin(t) / t, 2.0 * h * h / t2, math.cos(t)
    out[0, 0], out[0, 1], out[0, 2] = c + b * wx * wx, b * wx * wy - a * wz, b * wx * wz + a * wy
    out[1, 0], out[1, 1], out[1, 2] = b * wy * wx + a * wz, c + b * wy * wy, b * wy * wz - a * wx
    out[2, 0], out[2, 1], out[2, 2] = b * wz * wx - a * wy, b * wz * wy + a * wx, c + b * wz * wz


@njit(cache=True)
def attitude_step(
    R: Array,
    f: Array,
    gyro: Array,
    acc: Array,
    com_acc: Array,
    dt: float,
    low_pass: float,
    g: float,
    k_p: float,
    trust: float,
    R_out: Array,
    f_out: Array,
) -> None:
    """:func:`shortcycle.feedback.attitude.propagate`: the estimate ``R``, ``f`` one period
    ``dt`` later into ``R_out``, ``f_out`` (``f`` NaN: the low-pass starts from g along the
    estimate's up; ``low_pass`` is dt / its time constant)."""
    ax = acc[0] - (R[0, 0] * com_acc[0] + R[1, 0] * com_acc[1] + R[2, 0] * com_acc[2])
    ay = acc[1] - (R[0, 1] * com_acc[0] + R[1, 1] * com_acc[1] + R[2, 1] * com_acc[2])
    az = acc[2] - (R[0, 2] * com_acc[0] + R[1, 2] * com_acc[1] + R[2, 2] * com_acc[2])
    ux, uy, uz = R[2, 0], R[2, 1], R[2, 2]  # world z in the pelvis frame
    if math.isnan(f[0]):
        fx, fy, fz = g * ux, g * uy, g * uz
    else:
        fx, fy, fz = f[0], f[1], f[2]
    fx, fy, fz = fx + low_pass * (ax - fx), fy + low_pass * (ay - fy), fz + low_pass * (az - fz)
    wx, wy, wz = gyro[0], gyro[1], gyro[2]
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    if abs(norm - g) < trust * g:
        mx, my, mz = fx / norm, fy / norm, fz / norm  # measured up, pelvis frame
        wx += k_p * (my * uz - mz * uy)  # k_p (measured up x estimated up)
        wy += k_p * (mz * ux - mx * uz)
        wz += k_p * (mx * uy - my * ux)
    step = np.empty((3, 3))
    exp3(wx * dt, wy * dt, wz * dt, step)
    for i in range(3):
        r0, r1, r2 = R[i, 0], R[i, 1], R[i, 2]
        for j in range(3):
            R_out[i, j] = r0 * step[0, j] + r1 * step[1, j] + r2 * step[2, j]
    f_out[0], f_out[1], f_out[2] = fx, fy, fz


@njit(cache=True)
def place_soles(
    planned: Array, reference: int, c00: float, c10: float, px: float, py: float, out: Array
) -> None:
    """:func:`shortcycle.feedback.soles.soles_on_floor` into ``out`` (2, 3): the
    ``reference`` sole where ``planned`` (2, 3) puts it, the other from it by its pose in the
    reference sole's frame (rotation entries ``c00``, ``c10``, position ``px``, ``py`` [m]),
    both flat on the floor."""
    x, y, yaw = planned[reference, 0], planned[reference, 1], planned[reference, 2]
    c, s = math.cos(yaw), math.sin(yaw)
    other = 1 - reference
    out[reference, 0], out[reference, 1], out[reference, 2] = x, y, yaw
    out[other, 0] = x + c * px - s * py
    out[other, 1] = y + s * px + c * py
    out[other, 2] = yaw + math.atan2(c10, c00)


@njit(cache=True)
def flat(fz: float, tx: float, ty: float, half_x: float, half_y: float, loaded: float, inner: float) -> bool:
    """:func:`shortcycle.feedback.floor.flat_on_floor` of a sole's force ``fz`` [N] and
    torque ``tx``, ``ty`` [N m] (sole frame)."""
    if fz <= loaded:
        return False
    cop_x, cop_y = -ty / fz, tx / fz
    return abs(cop_x) < inner * half_x and abs(cop_y) < inner * half_y


@njit(cache=True)
def floor_step(
    normal: Array,
    nx: float,
    ny: float,
    nz: float,
    rate_xy: float,
    rate: float,
    still: float,
    cos_steepest: float,
) -> bool:
    """:func:`shortcycle.feedback.floor.follow`: the floor normal ``normal`` (3,) moved in
    place towards the loaded sole's normal (``nx``, ``ny``, ``nz``) at ``rate`` (dt / the
    time constant), unless the pelvis tips (``rate_xy`` [rad/s] at least ``still``) or the
    sole is steeper than the estimate accepts; whether it moved."""
    if rate_xy >= still or nz < cos_steepest:
        return False
    bx = normal[0] + rate * (nx - normal[0])
    by = normal[1] + rate * (ny - normal[1])
    bz = normal[2] + rate * (nz - normal[2])
    norm = math.sqrt(bx * bx + by * by + bz * bz)
    normal[0], normal[1], normal[2] = bx / norm, by / norm, bz / norm
    return True


@njit(cache=True)
def zmp_of_soles(force: Array, torque: Array, feet: Array, loaded: float, out: Array) -> None:
    """:func:`shortcycle.feedback.zmp.zmp_on_feet` into ``out`` (2,): the wrenches (2, 3) of
    the soles in their frames, each sole at ``feet`` (2, 3) on the floor; NaN when neither
    carries more than ``loaded`` [N]."""
    fz = mx = my = 0.0
    for k in range(2):
        f2 = force[k, 2]
        if f2 > loaded:  # the torque turned by the sole's yaw; the sole at (x, y, 0)
            c, s = math.cos(feet[k, 2]), math.sin(feet[k, 2])
            fz += f2
            mx += c * torque[k, 0] - s * torque[k, 1] + feet[k, 1] * f2  # (n + p x f)_x
            my += s * torque[k, 0] + c * torque[k, 1] - feet[k, 0] * f2  # (n + p x f)_y
    if fz == 0.0:
        out[0], out[1] = math.nan, math.nan
    else:
        out[0], out[1] = -my / fz, mx / fz


@njit(cache=True)
def torso_step(correction: Array, zmp: Array, reference: Array, k1: float, limit: float) -> None:
    """:meth:`shortcycle.feedback.torso.TorsoFeedback.update` in place: eq. (13),
    ``ΔXh += k1 (Pm - Ps)`` within ``±limit`` [m]; a NaN measurement leaves it."""
    mx, my, rx, ry = zmp[0], zmp[1], reference[0], reference[1]
    if math.isfinite(mx + my + rx + ry):
        x = correction[0] + k1 * (mx - rx)
        y = correction[1] + k1 * (my - ry)
        correction[0] = min(max(x, -limit), limit)
        correction[1] = min(max(y, -limit), limit)


@njit(cache=True)
def loaded_sole(feet: Array, zmp: Array) -> int:
    """:func:`shortcycle.feedback.soles.reference_sole`: 0 (left) or 1 (right), the planned
    sole (``feet`` (2, 3)) nearer to ``zmp`` (2,) [m]; ties go left."""
    dl = (feet[0, 0] - zmp[0]) ** 2 + (feet[0, 1] - zmp[1]) ** 2
    dr = (feet[1, 0] - zmp[0]) ** 2 + (feet[1, 1] - zmp[1]) ** 2
    return 0 if dl <= dr else 1


@njit(cache=True)
def shift_of(p: Array, s: Array) -> None:
    """What the next command moves the torso by, into ``s[S_SHIFT]``: the correction and,
    following the floor, the lean into its slope (:func:`shortcycle.feedback.floor.lean`)
    carried from the CoM to the pelvis."""
    s[19], s[20] = s[15], s[16]
    if p[P_FOLLOW] != 0.0:
        s[19] += (-p[P_COM_HEIGHT] * s[12] / s[14]) / p[P_COM_PER_PELVIS_X]
        s[20] += (-p[P_COM_HEIGHT] * s[13] / s[14]) / p[P_COM_PER_PELVIS_Y]


@njit(cache=True)
def period_feedback(p: Array, m: Array, s: Array) -> None:
    """One period's feedback: from the settings ``p`` and the measurements ``m``, the
    estimates ``s`` moved on in place (layouts in the module's constants).

    In order: the pelvis orientation (accelerometer gains of the alignment before
    ``P_ALIGN_TIME``); the soles, the loaded one where the plan puts it and the other from
    the encoders' kinematics; the floor's normal from the loaded sole, if it lies flat and
    the floor is followed (after the alignment); the measured ZMP on those soles; eq. (13);
    the next command's torso shift.
    """
    R, f = s[0:9].reshape(3, 3), s[9:12]
    aligning = m[IN_T] < p[P_ALIGN_TIME]
    k_p = p[P_K_ALIGN] if aligning else p[P_K_P]
    trust = p[P_TRUST_ALIGN] if aligning else p[P_TRUST]
    R_new, f_new = np.empty((3, 3)), np.empty(3)
    attitude_step(R, f, m[0:3], m[3:6], m[6:9], p[P_DT], p[P_LOW_PASS], p[P_G], k_p, trust, R_new, f_new)
    for i in range(3):  # element by element: numba compiles a slice assignment's shape errors
        f[i] = f_new[i]
        for j in range(3):
            R[i, j] = R_new[i, j]
    planned = m[9:15].reshape(2, 3)
    reference = loaded_sole(planned, m[15:17])
    H = m[29:61].reshape(2, 4, 4)
    A, B = H[reference], H[1 - reference]  # the reference sole and the other, pelvis frame
    # the other sole in the reference sole's frame: A_R^T B_R and A_R^T (B_p - A_p)
    dx, dy, dz = B[0, 3] - A[0, 3], B[1, 3] - A[1, 3], B[2, 3] - A[2, 3]
    px = A[0, 0] * dx + A[1, 0] * dy + A[2, 0] * dz
    py = A[0, 1] * dx + A[1, 1] * dy + A[2, 1] * dz
    c00 = A[0, 0] * B[0, 0] + A[1, 0] * B[1, 0] + A[2, 0] * B[2, 0]
    c10 = A[0, 1] * B[0, 0] + A[1, 1] * B[1, 0] + A[2, 1] * B[2, 0]
    feet = np.empty((2, 3))
    place_soles(planned, reference, c00, c10, px, py, feet)
    force, torque = m[17:23].reshape(2, 3), m[23:29].reshape(2, 3)
    if (
        p[P_FOLLOW] != 0.0
        and not aligning
        and flat(
            force[reference, 2],
            torque[reference, 0],
            torque[reference, 1],
            p[P_HALF_X],
            p[P_HALF_Y],
            p[P_LOADED],
            p[P_INNER],
        )
    ):
        g = m[0:3]
        rx = R[0, 0] * g[0] + R[0, 1] * g[1] + R[0, 2] * g[2]  # the rate in the world frame
        ry = R[1, 0] * g[0] + R[1, 1] * g[1] + R[1, 2] * g[2]
        n = np.empty(3)  # the loaded sole's normal in the gravity frame: R A_R e_z
        for i in range(3):
            n[i] = R[i, 0] * A[0, 2] + R[i, 1] * A[1, 2] + R[i, 2] * A[2, 2]
        rate_xy = math.hypot(rx, ry)
        floor_step(s[12:15], n[0], n[1], n[2], rate_xy, p[P_FLOOR_RATE], p[P_STILL], p[P_COS_STEEPEST])
    zmp_of_soles(force, torque, feet, p[P_LOADED], s[17:19])
    torso_step(s[15:17], s[17:19], m[15:17], p[P_K1], p[P_LIMIT])
    shift_of(p, s)


def warm_up() -> None:
    """Call the loop's kernels once on vectors of the loop's types: the first call of a
    compiled function loads it from numba's cache (tenths of a second), which a real-time
    loop would otherwise pay in its first period."""
    p, m, s = np.zeros(SETTINGS), np.zeros(INPUTS), estimates(np.eye(3))
    period_feedback(p, m, s)
    shift_of(p, s)
