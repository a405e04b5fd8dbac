"""Cart-table model discretised with piecewise-constant jerk (eqs. 2-6)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def cart_table_matrices(T: float, zh: float, g: float) -> tuple[Array, Array, Array]:
    """Discrete cart-table model ``q(k+1) = A q(k) + B u(k)``, ``p(k) = C q(k)`` (eqs. 4, 5).

    Args:
        T: Sampling period [s].
        zh: CoM height above the ZMP plane, qz - pz [m].
        g: Gravitational acceleration [m/s²].

    Returns:
        ``A`` (3x3), ``B`` (3x1), ``C`` (1x3) for the state [q, q̇, q̈] and the jerk input.
    """
    A = np.array([[1.0, T, T * T / 2.0], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    B = np.array([[T**3 / 6.0], [T * T / 2.0], [T]])
    C = np.array([[1.0, 0.0, -zh / g]])
    return A, B, C


def error_system_matrices(A: Array, B: Array, C: Array) -> tuple[Array, Array, Array]:
    """Augmented error system of eq. (6).

    With ``q*(k) = [p(k) - pref(k); Δq(k)]`` and input ``Δu(k)``,
    ``q*(k+1) = Ã q*(k) + B̃ Δu(k) + E Δpref(k+1)``.

    Returns:
        ``Ã`` (4x4), ``B̃`` (4x1) and ``E`` (4x1).
    """
    A_t = np.block([[np.ones((1, 1)), C @ A], [np.zeros((3, 1)), A]])
    B_t = np.vstack([C @ B, B])
    E = np.array([[-1.0], [0.0], [0.0], [0.0]])
    return A_t, B_t, E
