"""Batch ZMP preview control over a short horizon (eq. 8), built once per CoM height.

The closed loop of eq. (8) is linear in its start state and in the reference,
so its response over ``K`` samples is one matrix product. The matrices are
built once per CoM height of the gain table, by running the recursion of
eq. (8) on the unit vectors, and reused every cycle.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from shortcycle.exceptions import InputError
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


#: Response matrices kept for the whole process, most recently used last (about 0.4 MB each
#: for the main pass; a walk visits a few CoM heights, 1 mm apart).
_RESPONSES: OrderedDict[tuple[object, ...], tuple[Array, Array, PreviewGains]] = OrderedDict()
_RESPONSES_KEPT = 48


def response_matrices(gains: PreviewGains, n_generate: int) -> tuple[Array, Array, PreviewGains]:
    """The closed loop's response over ``n_generate`` samples to ``[q0 (3), u_prev, pref (K + N)]``:
    ``M_q`` (state, shape ((K + 1) 3, 4 + K + N)) and ``M_u`` (jerk, shape (K, 4 + K + N)).

    Built by running eq. (8) on the unit vectors (about 2 ms for the main pass); kept for
    the process, keyed on the gains themselves, so new generators (and a robot that comes
    back to a CoM height) reuse them.
    """
    key = (n_generate, gains.zh, gains.dt, gains.gravity, gains.Gx.tobytes(), gains.Gp.tobytes())
    cached = _RESPONSES.get(key)
    if cached is not None:
        _RESPONSES.move_to_end(key)
        return cached
    K, N = n_generate, gains.n_preview
    n_in = 4 + K + N  # [q0 (3), u_prev (1), pref (K + N)]
    eye = np.eye(n_in)
    q, u = simulate_preview(gains, eye[:3], eye[3], eye[4:], K)
    M_q = q.reshape((K + 1) * 3, n_in)
    cached = (np.ascontiguousarray(M_q), np.ascontiguousarray(u), gains)
    _RESPONSES[key] = cached
    while len(_RESPONSES) > _RESPONSES_KEPT:
        _RESPONSES.popitem(last=False)
    return cached


class PreviewController:
    """Preview control over ``n_generate`` samples with ``n_preview`` samples of preview.

    The response matrices for each CoM height are built on first use and kept.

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
        self._response: dict[int, tuple[Array, Array, PreviewGains]] = {}

    @property
    def n_reference(self) -> int:
        """Number of reference samples a call needs: K + N."""
        return self.n_generate + self.n_preview

    def gains(self, zh: float) -> PreviewGains:
        """Gains used for CoM height ``zh`` [m]."""
        return self._matrices(zh)[2]

    def _matrices(self, zh: float) -> tuple[Array, Array, PreviewGains]:
        i = self.table.index(zh)
        cached = self._response.get(i)
        if cached is None:
            gains = self.table.lookup(zh, self.n_preview)
            cached = response_matrices(gains, self.n_generate)
            if len(self._response) >= 64:
                self._response.clear()
            self._response[i] = cached
        return cached

    def prepare(self, zh: float, span: float) -> None:
        """Build the matrices of every grid height within ``span`` [m] of ``zh`` [m] that the
        table has."""
        step = self.table.params.zh_step
        for k in range(-round(span / step), round(span / step) + 1):
            height = zh + k * step
            if self.table.contains(height):
                self._matrices(height)

    def state_response(self, zh: float, dq0: Array, n: int) -> Array:
        """ZMP change [m] at samples 0..n-1 caused by a change ``dq0`` of the start state
        ([q, q̇, q̈] per axis, shape (3, n_axes)), with the references and the previous
        jerk unchanged: the first rows of the closed loop's response, shape (n, n_axes)."""
        M_q, _, gains = self._matrices(zh)
        q = (M_q[: 3 * n, :3] @ dq0).reshape(n, 3, -1)
        return q[:, 0, :] - (gains.zh / gains.gravity) * q[:, 2, :]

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
        M_q, M_u, gains = self._matrices(zh)
        K = self.n_generate
        x = np.concatenate([q0, u_prev[None, :], pref[: self.n_reference]], axis=0)
        q = (M_q @ x).reshape(K + 1, 3, -1)
        u = M_u @ x
        p = q[:, 0, :] - (gains.zh / gains.gravity) * q[:, 2, :]
        return PreviewResult(q=q, u=u, p=p)
