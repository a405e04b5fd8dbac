"""Velocity and acceleration limits of the free foot (paper Sec. 6, Table 2).

Limits apply per component in the support-foot frame (x forward, y left, yaw);
the support foot does not move during the swing, so these are the world-frame
derivatives turned by the support yaw.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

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
    """True if the cubic respects the limits."""
    v, a = peaks_in_support_frame(cubic, support_yaw)
    return bool(np.all(v <= limits.velocity * (1 + tol)) and np.all(a <= limits.acceleration * (1 + tol)))


def support_frame(vector: Array, support_yaw: float) -> Array:
    """(x, y, yaw) of a world-frame vector (a difference or a derivative) in the frame of a support
    foot turned by ``support_yaw`` [rad]."""
    c, s = math.cos(support_yaw), math.sin(support_yaw)
    x, y = float(vector[0]), float(vector[1])
    return np.array([c * x + s * y, -s * x + c * y, float(vector[2])])


def mean_velocity_bounds(
    v0: Array, duration: float, limits: SwingLimits, scale: float = 1.0
) -> tuple[Array, Array]:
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
        v0: Start velocity, shape (3,).
        duration: D > 0 [s].
        limits: The limits.
        scale: Factor on the limits (a tolerance).

    Returns:
        ``lo`` and ``hi``, each shape (3,).
    """
    V = limits.velocity * scale
    A = limits.acceleration * scale
    ad = A * duration
    hi = np.minimum(
        (V + v0 + np.sqrt(V * np.maximum(V - v0, 0.0))) / 3.0, (np.minimum(2 * v0, 4 * v0) + ad) / 6.0
    )
    lo = np.maximum(
        -(V - v0 + np.sqrt(V * np.maximum(V + v0, 0.0))) / 3.0, (np.maximum(2 * v0, 4 * v0) - ad) / 6.0
    )
    broken = np.abs(v0) > V
    return np.where(broken, np.inf, lo), np.where(broken, -np.inf, hi)


def largest_fraction(w_start: Array, w_end: Array, lo: Array, hi: Array) -> float:
    """The largest ``s`` in [0, 1] with ``lo <= w_start + s' (w_end - w_start) <= hi`` for every
    ``s'`` in [0, s], per component, ``w_start`` being taken as feasible (0 if even a small move
    away from it breaks a bound).

    Each bound of a component that moves cuts the segment once, so the feasible ``s`` form an
    interval around 0; components that do not move are not checked.
    """
    g = w_end - w_start
    s = 1.0
    for k in range(g.shape[0]):
        if g[k] > 0.0:
            s = min(s, (hi[k] - w_start[k]) / g[k])
        elif g[k] < 0.0:
            s = min(s, (lo[k] - w_start[k]) / g[k])
    return float(max(s, 0.0))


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
