"""Preview control: tracking, convergence, and the compiled recursion against numpy's."""

from __future__ import annotations

import numpy as np
import scipy.linalg

from shortcycle.preview.controller import PreviewController, simulate_preview


def test_com_converges_to_constant_zmp_reference(table) -> None:
    gains = table.lookup(0.8)
    K = 500
    pref = np.full((K + gains.n_preview, 2), (0.1, -0.05))
    q0 = np.zeros((3, 2))
    q, _ = simulate_preview(gains, q0, np.zeros(2), pref, K)
    np.testing.assert_allclose(q[-1, 0], (0.1, -0.05), atol=1e-6)
    np.testing.assert_allclose(q[-1, 1:], 0.0, atol=1e-6)


def test_compiled_recursion_equals_the_numpy_one(table) -> None:
    rng = np.random.default_rng(1)
    controller = PreviewController(table, 72, 160)
    for zh in (0.8, 0.62):
        gains = controller.gains(zh)
        q0 = rng.normal(size=(3, 2)) * [[0.1], [0.3], [1.0]]
        u_prev = rng.normal(size=2)
        pref = np.cumsum(rng.normal(scale=0.01, size=(232, 2)), axis=0)
        result = controller.run(zh, q0, u_prev, pref)
        q, u = simulate_preview(gains, q0, u_prev, pref, 72)
        np.testing.assert_allclose(result.q, q, atol=1e-10)
        np.testing.assert_allclose(result.u, u, atol=1e-7)


def test_state_follows_exact_jerk_integration(table) -> None:
    """q(k+1) from the matrix exponential of the triple integrator with held jerk,
    and p = q - zh/g q̈ (eq. 1)."""
    controller = PreviewController(table, 72, 160)
    pref = np.zeros((232, 2))
    pref[60:] = (0.05, 0.08)
    result = controller.run(0.8, np.zeros((3, 2)), np.zeros(2), pref)
    Ac = np.zeros((4, 4))
    Ac[:3, 1:] = np.eye(3)
    Phi = scipy.linalg.expm(Ac * 0.01)
    for k in range(72):
        for axis in range(2):
            x = np.append(result.q[k, :, axis], result.u[k, axis])
            np.testing.assert_allclose((Phi @ x)[:3], result.q[k + 1, :, axis], atol=1e-12)
    zh = controller.gains(0.8).zh
    np.testing.assert_allclose(result.p, result.q[:, 0] - zh / 9.81 * result.q[:, 2], atol=1e-15)


def test_previewed_step_is_tracked_closely(table) -> None:
    """A ZMP step 1 s ahead: the controller moves early and the error stays small."""
    gains = table.lookup(0.8)
    K = 300
    pref = np.zeros((K + 160, 1))
    pref[100:] = 0.1
    q, _ = simulate_preview(gains, np.zeros((3, 1)), np.zeros(1), pref, K)
    p = q[:, 0, 0] - gains.zh / 9.81 * q[:, 2, 0]
    error = p - pref[: K + 1, 0]
    assert abs(error[100]) > 0.01  # a step cannot be followed at the instant it happens
    assert np.abs(error[:95]).max() < 0.01
    assert np.abs(error[150:]).max() < 1e-3
    no_preview = gains.__class__(**{**gains.__dict__, "Gp": np.zeros(1)})
    q2, _ = simulate_preview(no_preview, np.zeros((3, 1)), np.zeros(1), pref, K)
    p2 = q2[:, 0, 0] - gains.zh / 9.81 * q2[:, 2, 0]
    assert np.abs(p2 - pref[: K + 1, 0]).max() > 2 * np.abs(error).max()
