"""Cubic polynomials in time with given end positions and velocities."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from shortcycle.exceptions import InputError

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Cubic:
    """``x(t) = c0 + c1 τ + c2 τ² + c3 τ³`` with ``τ = clip(t - t0, 0, t1 - t0)``.

    Coefficients may be vectors (one cubic per component). Outside [t0, t1]
    the position holds the nearer end's value, and the velocity and acceleration are zero
    (:func:`evaluate_cubic`).
    """

    t0: float
    t1: float
    c: Array  # shape (4, n)

    def position(self, t: Array) -> Array:
        """Position at times ``t`` (shape (m,)) -> shape (m, n)."""
        return evaluate_cubic(self, t, 0)

    def velocity(self, t: Array) -> Array:
        """First derivative at times ``t`` -> shape (m, n)."""
        return evaluate_cubic(self, t, 1)

    def acceleration(self, t: Array) -> Array:
        """Second derivative at times ``t`` -> shape (m, n)."""
        return evaluate_cubic(self, t, 2)


def hermite_cubic(t0: float, t1: float, p0: Array, v0: Array, p1: Array, v1: Array | None = None) -> Cubic:
    """The cubic with position ``p0``, velocity ``v0`` at ``t0`` and ``p1``, ``v1`` at ``t1``.

    ``v1`` defaults to zero (touch-down without horizontal velocity).
    """
    p0 = np.atleast_1d(np.asarray(p0, dtype=float))
    v0 = np.atleast_1d(np.asarray(v0, dtype=float))
    p1 = np.atleast_1d(np.asarray(p1, dtype=float))
    v1 = np.zeros_like(p1) if v1 is None else np.atleast_1d(np.asarray(v1, dtype=float))
    p0, v0, p1, v1 = np.broadcast_arrays(p0, v0, p1, v1)
    return hermite_floats(t0, t1, p0.tolist(), v0.tolist(), p1.tolist(), v1.tolist())


def hermite_floats(
    t0: float, t1: float, p0: Sequence[float], v0: Sequence[float], p1: Sequence[float], v1: Sequence[float]
) -> Cubic:
    """:func:`hermite_cubic` of components given as plain floats, one value each (every step
    designed ahead builds one for its three components, where numpy's per-call overhead
    would cost several times the arithmetic).

    With ``D = t1 - t0`` and ``δ = p1 - p0``: ``c2 = (3 δ - (2 v0 + v1) D) / D²`` and
    ``c3 = (-2 δ + (v0 + v1) D) / D³``; for ``D <= 0`` the cubic holds ``p1``.
    """
    D = t1 - t0
    if D <= 0.0:
        zeros = [0.0] * len(p1)
        return Cubic(t0, t0, np.array([list(p1), zeros, zeros, zeros], dtype=float))
    D2, D3 = D**2, D**3
    c2, c3 = [], []
    for a, va, b, vb in zip(p0, v0, p1, v1, strict=True):
        delta = b - a
        c2.append((3.0 * delta - (2.0 * va + vb) * D) / D2)
        c3.append((-2.0 * delta + (va + vb) * D) / D3)
    return Cubic(t0, t1, np.array([list(p0), list(v0), c2, c3], dtype=float))


def evaluate_cubic(cubic: Cubic, t: Array, order: int) -> Array:
    """Derivative of order 0, 1 or 2 of ``cubic`` at times ``t`` -> shape (m, n).

    Before t0 the cubic holds its start; after t1 its end (position held,
    velocity and acceleration zero).
    """
    t = np.asarray(t, dtype=float)
    span = max(cubic.t1 - cubic.t0, 0.0)
    c0, c1, c2, c3 = cubic.c
    if order == 0 and t.shape[0] and float(t.min()) - cubic.t0 >= span:
        # all at or past the end (a posture long reached): the held end, computed once
        held = np.empty((t.shape[0], *np.shape(c0)))
        held[:] = c0 + span * (c1 + span * (c2 + span * c3))
        return held if held.ndim == 2 else held[:, None]
    tau = np.clip(t - cubic.t0, 0.0, span)[:, None]
    if order == 0:
        return c0 + tau * (c1 + tau * (c2 + tau * c3))
    inside = ((t >= cubic.t0) & (t <= cubic.t1))[:, None]
    if order == 1:
        return np.where(inside, c1 + tau * (2.0 * c2 + 3.0 * tau * c3), 0.0)
    if order == 2:
        return np.where(inside, 2.0 * c2 + 6.0 * tau * c3, 0.0)
    raise InputError("order", f"must be 0, 1 or 2, got {order}")


def cubic_state(cubic: Cubic, t: float) -> tuple[list[float], list[float]]:
    """Position and velocity of ``cubic`` at one time ``t`` [s], as plain floats:
    :func:`evaluate_cubic` of orders 0 and 1 at one sample, the same arithmetic (a replan
    starts from this state every cycle)."""
    tau = min(max(t - cubic.t0, 0.0), max(cubic.t1 - cubic.t0, 0.0))  # as np.clip
    inside = cubic.t0 <= t <= cubic.t1
    c0, c1, c2, c3 = cubic.c.tolist()
    position = [a + tau * (b + tau * (c + tau * d)) for a, b, c, d in zip(c0, c1, c2, c3, strict=True)]
    if not inside:
        return position, [0.0] * len(c1)
    velocity = [b + tau * (2.0 * c + 3.0 * tau * d) for b, c, d in zip(c1, c2, c3, strict=True)]
    return position, velocity


def cubic_peaks(cubic: Cubic) -> tuple[Array, Array]:
    """Largest |velocity| and |acceleration| of each component over [t0, t1].

    The velocity of a cubic is a parabola (extremum at its vertex or the ends);
    the acceleration is linear (extremum at an end).
    """
    D = max(cubic.t1 - cubic.t0, 0.0)
    _, c1, c2, c3 = cubic.c
    candidates = [np.zeros_like(c1), np.full_like(c1, D)]
    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = np.where(c3 != 0.0, -c2 / (3.0 * c3), 0.0)
    candidates.append(np.clip(vertex, 0.0, D))
    tau = np.stack(candidates)
    v = np.abs(c1 + tau * (2.0 * c2 + 3.0 * tau * c3)).max(axis=0)
    a = np.maximum(np.abs(2.0 * c2), np.abs(2.0 * c2 + 6.0 * D * c3))
    return v, a
