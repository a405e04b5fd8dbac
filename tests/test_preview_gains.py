"""Preview gains: Riccati equation, stability, the table and its cache."""

from __future__ import annotations

import json
import zipfile
from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg

from shortcycle.cli import main
from shortcycle.exceptions import GainTableRangeError, InputError
from shortcycle.generation.generator import PatternGenerator
from shortcycle.parameters import Parameters, PreviewParameters
from shortcycle.preview.gains import riccati_solution, solve_preview_gains
from shortcycle.preview.model import cart_table_matrices, error_system_matrices
from shortcycle.preview.table import build_gain_table, load_gain_table


def independent_gains(
    zh: float, T: float = 0.01, r1: float = 1e7, r2: float = 10.0, g: float = 9.81, n: int = 160
):
    """Gains built without the package: discretise the jerk integrator with the matrix
    exponential, write the error system by hand, solve the DARE, and get the preview
    gains from the closed-loop costate recursion."""
    Ac = np.zeros((4, 4))
    Ac[:3, 1:] = np.eye(3)  # [q, qd, qdd, u] with u held constant
    Phi = scipy.linalg.expm(Ac * T)
    A, B = Phi[:3, :3], Phi[:3, 3:4]
    C = np.array([[1.0, 0.0, -zh / g]])
    # state [e, dq]: e(k+1) = e(k) + C A dq(k) + C B du(k) - dpref(k+1)
    F = np.zeros((4, 4))
    F[0, 0] = 1.0
    F[0, 1:] = (C @ A).ravel()
    F[1:, 1:] = A
    G = np.vstack([C @ B, B])
    P = scipy.linalg.solve_discrete_are(F, G, np.diag([r1, 0, 0, 0]), np.array([[r2]]))
    K = np.linalg.solve(r2 + G.T @ P @ G, G.T @ P @ F)
    Fc = F - G @ K
    gp = []
    X = -P @ np.array([[1.0], [0], [0], [0]])
    for _ in range(n):
        gp.append((np.linalg.solve(r2 + G.T @ P @ G, G.T @ X)).item())
        X = Fc.T @ X
    return K.ravel(), np.array(gp), P, F, G


@pytest.mark.parametrize("zh", [0.05, 0.5, 0.8, 1.0])
def test_riccati_residual_is_zero(zh: float) -> None:
    A_t, B_t, _ = error_system_matrices(*cart_table_matrices(0.01, zh, 9.81))
    P = riccati_solution(zh, 0.01, 1e7, 10.0, 9.81)
    Q, R = np.diag([1e7, 0, 0, 0]), np.array([[10.0]])
    S = R + B_t.T @ P @ B_t
    residual = A_t.T @ P @ A_t - P - A_t.T @ P @ B_t @ np.linalg.solve(S, B_t.T @ P @ A_t) + Q
    assert np.abs(residual).max() < 1e-8 * np.abs(P).max()
    assert np.allclose(P, P.T, rtol=1e-10, atol=0.0)
    assert np.all(np.linalg.eigvalsh(0.5 * (P + P.T)) > -1e-6 * np.abs(P).max())


@pytest.mark.parametrize("zh", [0.01, 0.3, 0.8, 1.0])
def test_closed_loop_poles_inside_unit_circle(zh: float) -> None:
    gains = solve_preview_gains(zh)
    A_t, B_t, _ = error_system_matrices(*cart_table_matrices(0.01, zh, 9.81))
    poles = np.linalg.eigvals(A_t - B_t @ gains.Gx[None, :])
    assert np.abs(poles).max() < 1.0


def test_gains_agree_with_independent_solution() -> None:
    gains = solve_preview_gains(0.8)
    Gx, Gp, *_ = independent_gains(0.8)
    np.testing.assert_allclose(gains.Gx, Gx, rtol=1e-6)
    np.testing.assert_allclose(gains.Gp, Gp, rtol=1e-6, atol=1e-9 * np.abs(Gp).max())
    # Gp(1) = -Gx(1): the first preview gain cancels the error feedback of a step seen one sample ahead
    assert gains.Gp[0] == pytest.approx(-gains.Gx[0], rel=1e-9)


def test_table_entries_equal_direct_solves(table) -> None:
    rng = np.random.default_rng(0)
    for i in rng.choice(table.zh.shape[0], size=12, replace=False):
        direct = solve_preview_gains(float(table.zh[i]), n_preview=table.Gp.shape[1])
        np.testing.assert_allclose(table.Gx[i], direct.Gx, rtol=1e-12)
        np.testing.assert_allclose(table.Gp[i], direct.Gp, rtol=1e-10, atol=1e-12)
    assert table.zh[0] == pytest.approx(0.001)
    assert table.zh[-1] == pytest.approx(1.0)
    assert table.zh.shape == (1000,)


def test_lookup_takes_nearest_entry_and_rejects_outside(table) -> None:
    assert table.lookup(0.8004).zh == pytest.approx(0.800)
    assert table.lookup(0.8006).zh == pytest.approx(0.801)
    assert table.lookup(0.8, 70).Gp.shape == (70,)
    for bad in (0.0, 1.2, -0.5, float("nan")):
        with pytest.raises(GainTableRangeError, match=r"\[0.001, 1.0\]"):
            table.lookup(bad)


def test_cache_equals_the_built_table(tmp_path) -> None:
    params = PreviewParameters()
    built = load_gain_table(params, directory=tmp_path, progress=False)
    assert len(list(tmp_path.glob("*.npz"))) == 1
    loaded = load_gain_table(params, directory=tmp_path, progress=False)
    np.testing.assert_array_equal(loaded.Gp, built.Gp)
    other = load_gain_table(
        PreviewParameters(r2=20.0, zh_min=0.7, zh_max=0.9), directory=tmp_path, progress=False
    )
    assert len(list(tmp_path.glob("*.npz"))) == 2  # keyed by its parameters
    assert not np.allclose(other.lookup(0.8).Gx, built.lookup(0.8).Gx)


def _truncate(path) -> None:
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def _drop_gp(path) -> None:
    with np.load(path) as data:
        np.savez(path, zh=data["zh"], Gx=data["Gx"])


def _short_gp(path) -> None:
    with np.load(path) as data:
        np.savez(path, zh=data["zh"], Gx=data["Gx"], Gp=data["Gp"][:, :10])


def _nan_gx(path) -> None:
    with np.load(path) as data:
        np.savez(path, zh=data["zh"], Gx=np.full_like(data["Gx"], np.nan), Gp=data["Gp"])


def _pickled(path) -> None:
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("zh.npy", b"\x93NUMPY garbage")


@pytest.mark.parametrize(
    "damage",
    [
        lambda path: path.write_bytes(b"not a numpy file"),
        lambda path: path.write_bytes(b""),
        _truncate,
        _drop_gp,
        _short_gp,
        _nan_gx,
        _pickled,
    ],
    ids=["garbage", "empty", "truncated", "missing-key", "wrong-shape", "non-finite", "bad-member"],
)
def test_damaged_cache_is_rebuilt(tmp_path, capsys, damage) -> None:
    params = PreviewParameters(zh_min=0.5, zh_max=0.6)
    load_gain_table(params, directory=tmp_path, progress=False)
    (path,) = tmp_path.glob("*.npz")
    damage(path)
    table = load_gain_table(params, directory=tmp_path, progress=False)
    np.testing.assert_allclose(table.Gx, build_gain_table(params, progress=False).Gx)
    assert "damaged; rebuilding" in capsys.readouterr().err
    again = load_gain_table(params, directory=tmp_path, progress=False)  # the rebuilt file is sound
    np.testing.assert_array_equal(again.Gp, table.Gp)
    assert capsys.readouterr().err == ""


def test_cli_gains_json_agrees_with_independent_dare(capsys) -> None:
    assert main(["gains", "--zh", "0.8", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data) == {"zh", "dt", "r1", "r2", "Gx", "Gp"}
    assert (data["zh"], data["dt"], data["r1"], data["r2"]) == (0.8, 0.01, 1e7, 10.0)
    Gx, Gp, *_ = independent_gains(0.8)
    np.testing.assert_allclose(data["Gx"], Gx, rtol=1e-6)
    np.testing.assert_allclose(data["Gp"], Gp, rtol=1e-6, atol=1e-9 * np.abs(Gp).max())


def test_cli_gains_out_of_range_is_an_error(capsys) -> None:
    assert main(["gains", "--zh", "1.5"]) == 2
    assert "--zh: 1.5 m is outside the gain table" in capsys.readouterr().err


def test_cli_gains_preview_takes_whole_samples(capsys) -> None:
    assert main(["gains", "--zh", "0.8", "--json", "--preview", "0.7"]) == 0
    assert len(json.loads(capsys.readouterr().out)["Gp"]) == 70


@pytest.mark.parametrize(
    ("field", "value"),
    [("dt", 0.005), ("gravity", 1.62), ("r1", 1e5), ("r2", 1.0), ("zh_max", 1.2), ("zh_min", 0.002)],
)
def test_a_generator_refuses_the_gain_table_of_other_preview_parameters(field: str, value: float) -> None:
    """A table serves only the parameters it was built for: with another period (or gravity,
    or weights) the cart-table model and its gains would run at the table's own, and the
    pattern, emitted at the parameters' period, would come out at the wrong speed."""
    table = load_gain_table(PreviewParameters())
    other = Parameters(preview=replace(PreviewParameters(), **{field: value}))
    with pytest.raises(InputError, match=f"table.{field}"):
        PatternGenerator(params=other, table=table, whole_body=False)
    shorter = Parameters(preview=replace(PreviewParameters(), preview_main=0.8, preview_correction=0.35))
    PatternGenerator(params=shorter, table=table, whole_body=False)  # fewer gains of the same table: served
    with pytest.raises(ValueError, match="read-only"):
        table.lookup(0.8).Gp[0] = 0.0  # the table is shared: its gains cannot be written through a lookup
