"""Velocity and acceleration limits of the free foot (paper Sec. 6, Table 2).

Limits apply per component in the support-foot frame (x forward, y left, yaw);
the support foot does not move during the swing, so these are the world-frame
derivatives turned by the support yaw.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from shortcycle.exceptions import InputError
from shortcycle.swing.cubic import Cubic, cubic_peaks

Array = NDArray[np.float64]


@dataclass(frozen=True)
class SwingLimits:
    """Largest |velocity| and |acceleration| of (x, y, yaw) in the support frame.

    Attributes:
        velocity: [m/s, m/s, rad/s], shape (3,).
        acceleration: [m/s², m/s², rad/s²], shape (3,).
    """

    velocity: Array
    acceleration: Array

    @staticmethod
    def of(velocity: tuple[float, float, float], acceleration: tuple[float, float, float]) -> SwingLimits:
        """Limits from tuples."""
        return SwingLimits(np.array(velocity, dtype=float), np.array(acceleration, dtype=float))


def peaks_in_support_frame(cubic: Cubic, support_yaw: float) -> tuple[Array, Array]:
    """Peak |velocity| and |acceleration| of a (x, y, yaw) cubic over its interval, in the
    frame of a support foot turned by ``support_yaw`` [rad]."""
    c, s = np.cos(support_yaw), np.sin(support_yaw)
    coefficients = cubic.c.copy()
    x, y = coefficients[:, 0].copy(), coefficients[:, 1].copy()
    coefficients[:, 0] = c * x + s * y
    coefficients[:, 1] = -s * x + c * y
    return cubic_peaks(Cubic(cubic.t0, cubic.t1, coefficients))


def within_limits(cubic: Cubic, support_yaw: float, limits: SwingLimits, tol: float = 1e-9) -> bool:
    """True if the (x, y, yaw) cubic respects the limits (with a relative slack ``tol``).

    The peaks of :func:`peaks_in_support_frame`, component by component, compiled
    (:func:`_within`): this check runs for every landing the generator considers.
    """
    check_pose_limits(limits)
    if cubic.c.shape != (4, 3):
        raise InputError("cubic", f"must be of x, y, yaw (coefficients (4, 3)), got {cubic.c.shape}")
    duration = max(cubic.t1 - cubic.t0, 0.0)
    return bool(_within(cubic.c, duration, support_yaw, limits.velocity, limits.acceleration, 1.0 + tol))


def check_pose_limits(limits: SwingLimits) -> None:
    """Refuse limits that are not of (x, y, yaw), one value each, as the compiled checks read them."""
    if limits.velocity.shape != (3,) or limits.acceleration.shape != (3,):
        shapes = f"{limits.velocity.shape} and {limits.acceleration.shape}"
        raise InputError("limits", f"must be of x, y, yaw, one value each; got shapes {shapes}")


@njit(cache=True)
def _within(
    c: Array, duration: float, support_yaw: float, velocity: Array, acceleration: Array, slack: float
) -> bool:
    """:func:`within_limits` of the coefficients ``c`` (4, 3) over ``duration`` [s], the limits
    times ``slack``."""
    cs, sn = math.cos(support_yaw), math.sin(support_yaw)
    c1 = _turned(cs, sn, c[1, 0], c[1, 1], c[1, 2])
    c2 = _turned(cs, sn, c[2, 0], c[2, 1], c[2, 2])
    c3 = _turned(cs, sn, c[3, 0], c[3, 1], c[3, 2])
    for k in range(3):
        v_peak, a_peak = component_peaks(c1[k], c2[k], c3[k], duration)
        if v_peak > velocity[k] * slack or a_peak > acceleration[k] * slack:
            return False
    return True


@njit(cache=True)
def component_peaks(c1: float, c2: float, c3: float, duration: float) -> tuple[float, float]:
    """Largest |velocity| and |acceleration| over [0, duration] of ``c0 + c1 τ + c2 τ² + c3 τ³``:
    the velocity at the ends or at its vertex ``τ = -c2 / (3 c3)`` if inside; the acceleration,
    linear, at the ends (as :func:`~shortcycle.swing.cubic.cubic_peaks`)."""
    D = duration
    v = max(abs(c1), abs(c1 + D * (2.0 * c2 + 3.0 * D * c3)))
    if c3 != 0.0:
        vertex = -c2 / (3.0 * c3)
        if 0.0 < vertex < D:
            v = max(v, abs(c1 + vertex * (2.0 * c2 + 3.0 * vertex * c3)))
    return v, max(abs(2.0 * c2), abs(2.0 * c2 + 6.0 * D * c3))


def support_frame(vector: Sequence[float], support_yaw: float) -> tuple[float, float, float]:
    """(x, y, yaw) of a world-frame vector (a difference or a derivative) in the frame of a support
    foot turned by ``support_yaw`` [rad]. Plain Python, the arithmetic of :func:`_turned`: the
    step timing calls it on the generation path, where a compiled function's first call from Python
    would load it from numba's cache (2 ms, measured, in a generator already set up)
    at the first push."""
    c, s = math.cos(support_yaw), math.sin(support_yaw)
    x, y, yaw = (float(v) for v in vector)
    return c * x + s * y, -s * x + c * y, yaw


@njit(cache=True)
def _turned(cs: float, sn: float, x: float, y: float, yaw: float) -> tuple[float, float, float]:
    """(x, y, yaw) turned into the frame whose yaw has cosine ``cs`` and sine ``sn``."""
    return cs * x + sn * y, -sn * x + cs * y, yaw


def mean_velocity_bounds(
    v0: Sequence[float], duration: float, limits: SwingLimits, scale: float = 1.0
) -> tuple[list[float], list[float]]:
    """Per component, the interval [lo, hi] of the mean velocity ``w = (p1 - p0) / D`` for which the
    cubic from ``p0`` with velocity ``v0`` to ``p1`` at rest ``D = duration`` later respects the
    limits (times ``scale``), all in the same (support) frame.

    With ``u = τ / D`` the velocity of that cubic is ``w φ(u) + v0 ψ(u)``, ``φ = 6 u (1 - u)``,
    ``ψ = (1 - u)(1 - 3 u)``, and its acceleration, linear in ``u``, has its extremes
    ``(6 w - 4 v0) / D`` at the start and ``(2 v0 - 6 w) / D`` at the end:

    * acceleration: ``|6 w - 4 v0| <= A D`` and ``|6 w - 2 v0| <= A D``;
    * velocity: ``|v0| <= V`` at the start, and ``w <= (V - v0 ψ) / φ`` over ``0 < u < 1``,
      whose minimum (one stationary point, at ``u = √k / (√k + √V)``, ``k = V - v0``) is
      ``(V + v0 + √(V (V - v0))) / 3``; the lower bound is the mirror image
      ``-(V - v0 + √(V (V + v0))) / 3``. At rest (``v0 = 0``) both give the familiar peak
      ``1.5 |w| <= V``.

    A component whose start velocity already breaks its limit has an empty interval (lo > hi).

    Args:
        v0: Start velocity, one value per component of the limits.
        duration: D > 0 [s].
        limits: The limits.
        scale: Factor on the limits (a tolerance).

    Returns:
        ``lo`` and ``hi``, one value per component (:func:`_velocity_bounds`, compiled: this
        runs for every landing designed).
    """
    v = np.asarray(v0, dtype=float)
    if v.shape != limits.velocity.shape or v.shape != limits.acceleration.shape:
        wanted = limits.velocity.shape[0]
        raise InputError("v0", f"must have one value per limit ({wanted}), got shape {v.shape}")
    lo, hi = _velocity_bounds(v, float(duration), limits.velocity, limits.acceleration, float(scale))
    return lo.tolist(), hi.tolist()


@njit(cache=True)
def _velocity_bounds(
    v0: Array, duration: float, velocity: Array, acceleration: Array, scale: float
) -> tuple[Array, Array]:
    """:func:`mean_velocity_bounds` on arrays."""
    n = v0.shape[0]
    lo, hi = np.empty(n), np.empty(n)
    for k in range(n):
        v, V, A = v0[k], velocity[k] * scale, acceleration[k] * scale
        if abs(v) > V:
            lo[k], hi[k] = math.inf, -math.inf
            continue
        ad = A * duration
        hi[k] = min((V + v + math.sqrt(V * (V - v))) / 3.0, (min(2.0 * v, 4.0 * v) + ad) / 6.0)
        lo[k] = max(-(V - v + math.sqrt(V * (V + v))) / 3.0, (max(2.0 * v, 4.0 * v) - ad) / 6.0)
    return lo, hi


@njit(cache=True)
def largest_fraction(w_start: Array, w_end: Array, lo: Array, hi: Array) -> float:
    """The largest ``s`` in [0, 1] with ``lo <= w_start + s' (w_end - w_start) <= hi`` for every
    ``s'`` in [0, s], per component, ``w_start`` being taken as feasible (0 if even a small move
    away from it breaks a bound).

    Each bound of a component that moves cuts the segment once, so the feasible ``s`` form an
    interval around 0; components that do not move are not checked.
    """
    s = 1.0
    for k in range(w_start.shape[0]):
        g = w_end[k] - w_start[k]
        if g > 0.0:
            s = min(s, (hi[k] - w_start[k]) / g)
        elif g < 0.0:
            s = min(s, (lo[k] - w_start[k]) / g)
    return max(s, 0.0)


@njit(cache=True)
def closed_form_fraction(
    feasible: Array,
    wanted: Array,
    p0: Array,
    v0: Array,
    duration: float,
    support_yaw: float,
    velocity: Array,
    acceleration: Array,
    tolerance: float,
) -> float:
    """The largest fraction ``s*`` of the segment from ``feasible`` to ``wanted`` (x, y, yaw,
    world frame) whose landing the cubic from ``p0`` with velocity ``v0`` reaches at rest
    ``duration`` [s] later within the limits, in the frame of the support foot turned by
    ``support_yaw`` [rad]: the mean velocities of the segment's ends against
    :func:`mean_velocity_bounds` (:func:`largest_fraction`). The wanted end is taken if within
    the limits' relative slack ``tolerance``. Arrays of shape (3,)."""
    cs, sn = math.cos(support_yaw), math.sin(support_yaw)
    a = (feasible - p0) / duration
    b = (wanted - p0) / duration
    v = np.array(_turned(cs, sn, v0[0], v0[1], v0[2]))
    w_feasible = np.array(_turned(cs, sn, a[0], a[1], a[2]))
    w_wanted = np.array(_turned(cs, sn, b[0], b[1], b[2]))
    lo, hi = _velocity_bounds(v, duration, velocity, acceleration, 1.0)
    s = largest_fraction(w_feasible, w_wanted, lo, hi)
    if s < 1.0:
        lo, hi = _velocity_bounds(v, duration, velocity, acceleration, 1.0 + 0.5 * tolerance)
        if largest_fraction(w_feasible, w_wanted, lo, hi) >= 1.0:
            s = 1.0
    return s


def bisect_fraction(feasible: Callable[[float], bool], resolution: float) -> tuple[float, int]:
    """The farthest feasible fraction in [0, 1] to within ``resolution``, by bisection.

    ``feasible(0)`` is taken as true and not evaluated; the feasible fractions are taken to be an
    interval around 0 (they are for the limits of a replanned cubic, each being convex in the
    target). ``feasible(1)`` is evaluated first.

    Returns:
        The fraction (feasible, or 0) and the number of evaluations of ``feasible``.
    """
    if feasible(1.0):
        return 1.0, 1
    lo, hi, evaluations = 0.0, 1.0, 1
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        evaluations += 1
        if feasible(mid):
            lo = mid
        else:
            hi = mid
    return lo, evaluations


def warm_up(limits: SwingLimits) -> None:
    """Call the compiled checks once on arguments of their types: the first call of a
    compiled function loads it from numba's cache (milliseconds, a few tenths of a second for
    the first in a process), which the cycle that designs the first step would otherwise pay."""
    zero = np.zeros(3)
    closed_form_fraction(zero, zero, zero, zero, 1.0, 0.0, limits.velocity, limits.acceleration, 0.0)
    _within(np.zeros((4, 3)), 1.0, 0.0, limits.velocity, limits.acceleration, 1.0)
