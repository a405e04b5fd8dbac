"""Preview gains from the discrete algebraic Riccati equation (eqs. 7, 8)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from shortcycle.preview.model import cart_table_matrices, error_system_matrices

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PreviewGains:
    """Gains of the optimal preview servo, eq. (8).

    ``Δu(k) = -Gx q*(k) - Σ_{j=1..N} Gp(j) Δpref(k+j)`` with
    ``q*(k) = [p(k) - pref(k), Δq(k), Δq̇(k), Δq̈(k)]``.

    Attributes:
        zh: CoM height above the ZMP plane [m].
        dt: Sampling period T [s].
        r1: Weight on the ZMP error.
        r2: Weight on the jerk increment.
        gravity: g [m/s²].
        Gx: State feedback gain, shape (4,).
        Gp: Preview gains Gp(1..N), shape (N,); ``Gp[j - 1]`` is Gp(j).
    """

    zh: float
    dt: float
    r1: float
    r2: float
    gravity: float
    Gx: Array
    Gp: Array

    @property
    def n_preview(self) -> int:
        """Number of preview samples N."""
        return int(self.Gp.shape[0])


def riccati_solution(zh: float, dt: float, r1: float, r2: float, g: float) -> Array:
    """Solution P (4x4) of the DARE of the error system with Q = diag(R1, 0, 0, 0), R = R2."""
    A_t, B_t, _ = error_system_matrices(*cart_table_matrices(dt, zh, g))
    Q = np.diag([r1, 0.0, 0.0, 0.0])
    R = np.array([[r2]])
    return np.asarray(scipy.linalg.solve_discrete_are(A_t, B_t, Q, R), dtype=float)


def gains_from_riccati(
    P: Array, zh: float, dt: float, r2: float, g: float, n_preview: int
) -> tuple[Array, Array]:
    """Gx and Gp(1..N) from the Riccati solution P (eq. 8).

    ``Gx = (R2 + B̃ᵀPB̃)⁻¹ B̃ᵀ P Ã`` and
    ``Gp(j) = (R2 + B̃ᵀPB̃)⁻¹ B̃ᵀ (Ãcᵀ)^(j-1) P E``, with ``Ãc = Ã - B̃ Gx``;
    E enters because a reference increment lowers the error state.
    """
    A_t, B_t, E = error_system_matrices(*cart_table_matrices(dt, zh, g))
    scale = 1.0 / (r2 + float((B_t.T @ P @ B_t)[0, 0]))
    Gx = scale * (B_t.T @ P @ A_t)
    Ac_T = (A_t - B_t @ Gx).T
    Gp = np.empty(n_preview)
    w = P @ E
    for j in range(n_preview):
        Gp[j] = scale * float((B_t.T @ w)[0, 0])
        w = Ac_T @ w
    return Gx.ravel(), Gp


def solve_preview_gains(
    zh: float, dt: float = 0.01, r1: float = 1e7, r2: float = 10.0, n_preview: int = 160, g: float = 9.81
) -> PreviewGains:
    """Solve the preview gains for one CoM height directly (no table).

    Args:
        zh: CoM height above the ZMP plane [m].
        dt: Sampling period [s].
        r1: Weight on the ZMP error.
        r2: Weight on the jerk increment.
        n_preview: Number of preview samples N.
        g: Gravitational acceleration [m/s²].
    """
    P = riccati_solution(zh, dt, r1, r2, g)
    Gx, Gp = gains_from_riccati(P, zh, dt, r2, g, n_preview)
    return PreviewGains(zh=zh, dt=dt, r1=r1, r2=r2, gravity=g, Gx=Gx, Gp=Gp)
