"""ZMP preview control over a short horizon (eq. 8): the recursion from a start state."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from shortcycle.exceptions import InputError
from shortcycle.kernel_arrays import plain
from shortcycle.preview.gains import PreviewGains
from shortcycle.preview.model import cart_table_matrices
from shortcycle.preview.table import GainTable

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PreviewResult:
    """Output of one preview-control pass, for every axis at once.

    Attributes:
        q: CoM state [position m, velocity m/s, acceleration m/s²] at samples
            0..K, shape (K + 1, 3, n_axes).
        u: Jerk [m/s³] applied at samples 0..K-1, shape (K, n_axes).
        p: Cart-table ZMP ``C q`` [m] at samples 0..K, shape (K + 1, n_axes).
    """

    q: Array
    u: Array
    p: Array


def simulate_preview(
    gains: PreviewGains, q0: Array, u_prev: Array, pref: Array, n_generate: int
) -> tuple[Array, Array]:
    """Run the recursion of eq. (8) sample by sample.

    Works on any number of columns (axes, or unit vectors when building the
    response matrices).

    Args:
        gains: Preview gains (their N sets the preview length).
        q0: CoM state [q, q̇, q̈] at sample 0, shape (3, n).
        u_prev: Jerk at sample -1 [m/s³], shape (n,); it fixes Δq(0).
        pref: ZMP reference [m] at samples 0..K+N-1, shape (K + N, n).
        n_generate: Number K of samples to generate.

    Returns:
        ``q`` of shape (K + 1, 3, n) and ``u`` of shape (K, n).
    """
    A, B, C = cart_table_matrices(gains.dt, gains.zh, gains.gravity)
    K, N = n_generate, gains.n_preview
    if pref.shape[0] < K + N:
        raise InputError("pref", f"needs {K + N} samples (K + N), got {pref.shape[0]}")
    b = B.ravel()
    c = C.ravel()
    dpref = np.diff(pref[: K + N], axis=0)  # dpref[i] = pref(i+1) - pref(i)
    q = np.empty((K + 1, 3, q0.shape[1]))
    u = np.empty((K, q0.shape[1]))
    q[0] = q0
    q_before = np.linalg.solve(A, q0 - np.outer(b, u_prev))  # q(-1) from q(0) = A q(-1) + B u(-1)
    u_last = u_prev
    for k in range(K):
        e = c @ q[k] - pref[k]
        dq = q[k] - (q_before if k == 0 else q[k - 1])
        f = gains.Gp @ dpref[k : k + N]
        u_last = u_last - gains.Gx[0] * e - gains.Gx[1:] @ dq - f
        u[k] = u_last
        q[k + 1] = A @ q[k] + np.outer(b, u_last)
    return q, u


class PreviewController:
    """Preview control over ``n_generate`` samples with ``n_preview`` samples of preview.

    The recursion of eq. (8) runs compiled (:func:`_recursion`, the same recursion as
    :func:`simulate_preview`, equal to rounding): about 20 us for the main pass's 72 samples of 160 previewed
    references on both axes, with nothing to build per CoM height.

    Args:
        table: Precomputed gain table.
        n_generate: Samples K generated per call (main pass: 72 = s + tp2).
        n_preview: Preview samples N (main pass: 160; correction pass: 70).
    """

    def __init__(self, table: GainTable, n_generate: int, n_preview: int) -> None:
        if n_generate < 1:
            raise InputError("n_generate", f"must be at least 1 sample, got {n_generate}")
        if not 1 <= n_preview <= table.Gp.shape[1]:
            raise InputError("n_preview", f"must be in 1..{table.Gp.shape[1]} samples, got {n_preview}")
        self.table = table
        self.n_generate = n_generate
        self.n_preview = n_preview
        self._gains: dict[int, tuple[PreviewGains, Array, Array, Array, Array]] = {}
        self._steps: dict[tuple[int, int, int], Array] = {}

    @property
    def n_reference(self) -> int:
        """Number of reference samples a call needs: K + N."""
        return self.n_generate + self.n_preview

    def gains(self, zh: float) -> PreviewGains:
        """Gains used for CoM height ``zh`` [m]."""
        return self._system(zh)[0]

    def cart_table(self, zh: float) -> tuple[Array, Array, Array]:
        """A, b, c of the cart-table model (eq. 1) at the gains' height for ``zh`` [m]."""
        _, A, b, c, _ = self._system(zh)
        return A, b, c

    def _system(self, zh: float) -> tuple[PreviewGains, Array, Array, Array, Array]:
        """The gains at ``zh`` [m], the cart-table model's A, b, c (eq. 1) at their height, and
        A⁻¹."""
        i = self.table.index(zh)
        if i not in self._gains:
            gains = self.table.lookup(zh, self.n_preview)
            A, B, C = cart_table_matrices(gains.dt, gains.zh, gains.gravity)
            A_inv = np.asarray(np.linalg.inv(A), dtype=np.float64)
            self._gains[i] = (gains, A, np.ravel(B), np.ravel(C), A_inv)
        return self._gains[i]

    def _simulate(self, zh: float, q0: Array, u_prev: Array, pref: Array, K: int) -> PreviewResult:
        """K samples of eq. (8) from ``q0`` (3, n_axes) after jerk ``u_prev`` (n_axes,) on ``pref``."""
        gains, A, b, c, A_inv = self._system(zh)
        q_before = A_inv @ (q0 - np.outer(b, u_prev))  # q(-1) from q(0) = A q(-1) + B u(-1)
        axes = q0.shape[1]
        q, u, p = np.empty((K + 1, 3, axes)), np.empty((K, axes)), np.empty((K + 1, axes))
        inputs = (plain(q0), plain(q_before), plain(u_prev), plain(pref))
        _recursion(A, b, c, gains.Gx, gains.Gp, gains.zh / gains.gravity, *inputs, q, u, p)
        return PreviewResult(q=q, u=u, p=p)

    def state_response(self, zh: float, dq0: Array, n: int) -> Array:
        """ZMP change [m] at samples 0..n-1 caused by a change ``dq0`` of the start state
        ([q, q̇, q̈] per axis, shape (3, n_axes)), with the references and the previous
        jerk unchanged (the loop is linear: the loop run from ``dq0`` on a zero reference),
        shape (n, n_axes)."""
        if n < 1:
            raise InputError("n", f"must be at least 1 sample, got {n}")
        axes = dq0.shape[1]
        zero = np.zeros((n - 1 + self.n_preview, axes))
        return self._simulate(zh, dq0, np.zeros(axes), zero, n - 1).p

    def reference_response(self, zh: float, dpref: Array, n: int) -> Array:
        """ZMP change [m] at samples 0..n-1 caused by a change ``dpref`` [m] of the reference
        (samples 0.., shape (>= n - 1 + N, n_axes)), with the start state and the previous
        jerk unchanged: eqs. (16)-(17) for every sample of the preview at once (the loop run
        from rest on ``dpref``), shape (n, n_axes)."""
        if n < 1:
            raise InputError("n", f"must be at least 1 sample, got {n}")
        axes = dpref.shape[1]
        return self._simulate(
            zh, np.zeros((3, axes)), np.zeros(axes), dpref[: n - 1 + self.n_preview], n - 1
        ).p

    def step_response(self, zh: float, l: int, n: int) -> Array:
        """The change of the tracking error (ZMP minus reference) [m] at samples 0..n-1 when
        the reference moves by 1 m from sample ``l`` on (:meth:`reference_response` of that
        step, less the step itself), shape (n,); computed once per gain set, ``l`` and ``n``."""
        key = (self.table.index(zh), l, n)
        known = self._steps.get(key)
        if known is None:
            unit = np.zeros((self.n_preview + n - 1, 1))
            unit[l:] = 1.0
            known = self.reference_response(zh, unit, n)[:, 0] - unit[:n, 0]
            known.setflags(write=False)
            self._steps[key] = known
        return known

    def run(self, zh: float, q0: Array, u_prev: Array, pref: Array) -> PreviewResult:
        """Generate the CoM over K samples.

        Args:
            zh: CoM height above the ZMP plane [m], selects the gains.
            q0: Start state [q, q̇, q̈] per axis, shape (3, n_axes).
            u_prev: Jerk of the sample before the start per axis [m/s³], shape (n_axes,).
            pref: ZMP reference [m] at samples 0..K+N-1, shape (K + N, n_axes).
        """
        if pref.shape[0] < self.n_reference:
            raise InputError("pref", f"needs {self.n_reference} samples (K + N), got {pref.shape[0]}")
        return self._simulate(zh, q0, u_prev, pref[: self.n_reference], self.n_generate)


@njit(cache=True)
def _recursion(A, b, c, Gx, Gp, zh_g, q0, q_before, u_prev, pref, q, u, p):
    """Eq. (8) sample by sample, axis by axis, as :func:`simulate_preview` (into ``q``, ``u``),
    and the cart-table ZMP ``p = x - (zh / g) ẍ`` (eq. 1, ``zh_g`` = zh / g [s²]) into ``p``."""
    K, N = u.shape[0], Gp.shape[0]
    dpref = pref[1:] - pref[:-1]
    for axis in range(q0.shape[1]):
        for i in range(3):
            q[0, i, axis] = q0[i, axis]
        u_last = u_prev[axis]
        for k in range(K):
            e = c[0] * q[k, 0, axis] + c[1] * q[k, 1, axis] + c[2] * q[k, 2, axis] - pref[k, axis]
            feedback = Gx[0] * e
            for i in range(3):
                before = q_before[i, axis] if k == 0 else q[k - 1, i, axis]
                feedback += Gx[1 + i] * (q[k, i, axis] - before)
            f = 0.0
            for j in range(N):
                f += Gp[j] * dpref[k + j, axis]
            u_last = u_last - feedback - f
            u[k, axis] = u_last
            for i in range(3):
                q[k + 1, i, axis] = (
                    A[i, 0] * q[k, 0, axis] + A[i, 1] * q[k, 1, axis] + A[i, 2] * q[k, 2, axis]
                )
                q[k + 1, i, axis] += b[i] * u_last
        for k in range(K + 1):
            p[k, axis] = q[k, 0, axis] - zh_g * q[k, 2, axis]
