"""Velocity and acceleration limits of the free foot (paper Sec. 6, Table 2).

Limits apply per component in the support-foot frame (x forward, y left, yaw);
the support foot does not move during the swing, so these are the world-frame
derivatives turned by the support yaw.
"""

from __future__ import annotations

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


def step_towards(value: Array, goal: Array, step: Array) -> Array:
    """``value`` moved towards ``goal`` by at most ``step`` per component."""
    return np.asarray(value + np.clip(goal - value, -step, step))
