"""Figures in the style of the paper: positions against time."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import NDArray

from shortcycle.output import finished

Array = NDArray[np.float64]
Columns = Mapping[str, "Array | list[str]"]


def save_figure(fig: Any, path: Path) -> None:
    """Write ``fig`` to ``path`` (PNG, 110 dpi) whole or not at all, and close it."""
    try:
        with finished(path) as part:
            fig.savefig(part, dpi=110)
    finally:
        plt.close(fig)


def _col(columns: Columns, name: str) -> Array:
    return np.asarray(columns[name], dtype=float)


def _dress(ax: plt.Axes, ylabel: str, xlabel: str | None = None, ncol: int = 1) -> None:
    """Axis labels, a small legend where it fits best, and a light grid."""
    ax.set_ylabel(ylabel)
    if xlabel is not None:
        ax.set_xlabel(xlabel)
    ax.legend(loc="best", fontsize=8, ncol=ncol)
    ax.grid(alpha=0.3)


def plot_pattern(columns: Columns, path: Path, title: str = "") -> None:
    """x and y of CoM, reference and cart-table ZMP and both feet against time,
    and the path seen from above. Reads the columns of ``pattern.csv``."""
    t = _col(columns, "t")
    fig = plt.figure(figsize=(11, 8.5), constrained_layout=True)
    grid = fig.add_gridspec(2, 2, width_ratios=(2.2, 1))
    for row, axis in enumerate("xy"):
        ax = fig.add_subplot(grid[row, 0])
        ax.plot(t, _col(columns, f"lfoot_{axis}"), color="tab:blue", lw=1.0, label="left foot")
        ax.plot(t, _col(columns, f"rfoot_{axis}"), color="tab:red", lw=1.0, label="right foot")
        ax.plot(t, _col(columns, f"zmp_ref_{axis}"), color="k", lw=1.2, ls="--", label="reference ZMP")
        if f"zmp_gen_{axis}" in columns:
            ax.plot(t, _col(columns, f"zmp_gen_{axis}"), color="tab:green", lw=1.0, label="multibody ZMP")
        else:
            ax.plot(t, _col(columns, f"zmp_cart_{axis}"), color="tab:green", lw=1.0, label="cart-table ZMP")
        ax.plot(t, _col(columns, f"com_{axis}"), color="tab:orange", lw=1.8, label="CoM")
        ax.set_ylabel(f"{axis} [m]")
        ax.grid(alpha=0.3)
        if row == 1:
            ax.set_xlabel("time [s]")
        else:
            ax.legend(loc="best", fontsize=8, ncol=3)
    ax = fig.add_subplot(grid[:, 1])
    ax.plot(_col(columns, "zmp_ref_x"), _col(columns, "zmp_ref_y"), "k--", lw=1.0, label="reference ZMP")
    ax.plot(_col(columns, "com_x"), _col(columns, "com_y"), color="tab:orange", lw=1.8, label="CoM")
    for foot, color in (("lfoot", "tab:blue"), ("rfoot", "tab:red")):
        x, y, z = _col(columns, f"{foot}_x"), _col(columns, f"{foot}_y"), _col(columns, f"{foot}_z")
        ax.plot(x[z <= 1e-9], y[z <= 1e-9], ".", color=color, ms=3)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("seen from above")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title)
    save_figure(fig, path)


def _phase_changes(columns: Columns) -> tuple[Array, Array]:
    """Times of lift-off and of touch-down, from the phase column."""
    t = _col(columns, "t")
    phase = list(columns["phase"])
    lift, land = [], []
    for k in range(1, len(phase)):
        if phase[k] in ("LS", "RS") and phase[k - 1] not in ("LS", "RS"):
            lift.append(t[k])
        if phase[k - 1] in ("LS", "RS") and phase[k] not in ("LS", "RS"):
            land.append(t[k])
    return np.array(lift), np.array(land)


def plot_sudden_change(columns: Columns, path: Path, t_change: float, title: str) -> None:
    """Figs. 9/10: feet x, reference and generated ZMP x, commanded and adjusted landings,
    lift-off and touch-down marked; below, the ZMP error in x with the 0.02 m tolerance."""
    t = _col(columns, "t")
    fig, (ax, ax_err) = plt.subplots(
        2, 1, figsize=(11, 7.5), sharex=True, constrained_layout=True, gridspec_kw={"height_ratios": (2.2, 1)}
    )
    lift, land = _phase_changes(columns)
    for axis in (ax, ax_err):
        for k, x in enumerate(lift):
            axis.axvline(x, color="0.6", ls=":", lw=0.8, label="lift-off" if k == 0 and axis is ax else None)
        for k, x in enumerate(land):
            axis.axvline(
                x, color="0.3", ls="--", lw=0.8, label="touch-down" if k == 0 and axis is ax else None
            )
        said = f"command changes (taken at {t_change:.2f} s)"
        axis.axvline(t_change, color="tab:purple", lw=1.5, label=said if axis is ax else None)
        axis.grid(alpha=0.3)
    ax.plot(t, _col(columns, "lfoot_x"), color="tab:blue", lw=1.2, label="left foot")
    ax.plot(t, _col(columns, "rfoot_x"), color="tab:red", lw=1.2, label="right foot")
    ax.plot(t, _col(columns, "zmp_ref_x"), color="k", lw=1.2, ls="--", label="reference ZMP")
    ax.plot(t, _col(columns, "zmp_gen_x"), color="tab:green", lw=1.0, label="generated ZMP (multibody)")
    for name, color, label in (
        ("landing_cmd_x", "tab:orange", "commanded landing"),
        ("landing_adj_x", "tab:brown", "landing (adjusted)"),
    ):
        ax.plot(t, _col(columns, name), color=color, lw=0.0, marker=".", ms=2, label=label)
    ax.set_ylabel("x [m]")
    ax.legend(loc="upper left", fontsize=8, ncol=3)
    error = _col(columns, "zmp_gen_x") - _col(columns, "zmp_ref_x")
    ax_err.plot(t, 1e3 * error, color="tab:green", lw=1.0)
    ax_err.axhspan(-20, 20, color="tab:green", alpha=0.08)
    ax_err.axhline(20, color="tab:green", lw=0.8, ls="--")
    ax_err.axhline(-20, color="tab:green", lw=0.8, ls="--")
    ax_err.set_ylabel("ZMP error x [mm]")
    ax_err.set_xlabel("time [s]")
    fig.suptitle(title)
    save_figure(fig, path)


def plot_walk(pattern: Columns, sim: Columns, out: Path) -> None:
    """The plots of a closed-loop run: ``zmp.png``, ``torso.png``, ``feet.png``."""
    tp, ts = _col(pattern, "t"), _col(sim, "t")
    fig, axes = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True, constrained_layout=True)
    for ax, axis in zip(axes, "xy", strict=True):
        ax.plot(
            ts, _col(sim, f"zmp_meas_{axis}"), color="tab:red", lw=0.6, label="measured ZMP (sole sensors)"
        )
        ax.plot(
            tp,
            _col(pattern, f"zmp_gen_{axis}"),
            color="k",
            lw=1.0,
            label="reference ZMP (generator, Fig. 3 i)",
        )
        ax.set_ylabel(f"{axis} [m]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[1].set_xlabel("time [s]")
    fig.suptitle("ZMP: reference and measured")
    save_figure(fig, out / "zmp.png")

    fig, axes = plt.subplots(3, 1, figsize=(11, 8), sharex=True, constrained_layout=True)
    for ax, axis in zip(axes[:2], "xy", strict=True):
        ax.plot(tp, _col(pattern, f"base_{axis}"), color="k", lw=1.0, label="generated torso")
        ax.plot(ts, _col(sim, f"base_{axis}"), color="tab:blue", lw=0.8, label="executed torso (simulated)")
        ax.set_ylabel(f"{axis} [m]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[2].plot(ts, 1e3 * _col(sim, "corr_x"), lw=0.8, label="ΔXh x")
    axes[2].plot(ts, 1e3 * _col(sim, "corr_y"), lw=0.8, label="ΔXh y")
    _dress(axes[2], "feedback torso correction [mm]", "time [s]")
    fig.suptitle("Torso: generated and executed, and the feedback correction (eq. 13)")
    save_figure(fig, out / "torso.png")

    fig, (ax_t, ax_top) = plt.subplots(
        1, 2, figsize=(12, 5), constrained_layout=True, gridspec_kw={"width_ratios": (1.6, 1)}
    )
    for foot, color in (("lfoot", "tab:blue"), ("rfoot", "tab:red")):
        ax_t.plot(tp, _col(pattern, f"{foot}_x"), color=color, lw=1.0, label=f"{foot} x")
        ax_t.plot(tp, _col(pattern, f"{foot}_y"), color=color, lw=1.0, ls="--", label=f"{foot} y")
        x, y, z = _col(pattern, f"{foot}_x"), _col(pattern, f"{foot}_y"), _col(pattern, f"{foot}_z")
        ax_top.plot(x[z <= 1e-9], y[z <= 1e-9], ".", color=color, ms=2)
    ax_top.plot(_col(sim, "base_x"), _col(sim, "base_y"), color="k", lw=0.8, label="pelvis (simulated)")
    _dress(ax_t, "[m]", "time [s]", ncol=2)
    ax_top.set_aspect("equal", adjustable="datalim")
    _dress(ax_top, "y [m]", "x [m]")
    fig.suptitle("Feet (generated) and the simulated pelvis seen from above")
    save_figure(fig, out / "feet.png")


def plot_stepping(pattern: Columns, sim: Columns, out: Path) -> None:
    """Figs. 5 and 6 of the paper from a stepping-in-place run."""
    tp, ts = _col(pattern, "t"), _col(sim, "t")
    fig, (ax, ax_t) = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True, constrained_layout=True)
    ax.plot(tp, _col(pattern, "zmp_gen_y"), color="k", lw=1.0, label="reference ZMP y (generator)")
    ax.plot(ts, _col(sim, "zmp_meas_y"), color="tab:red", lw=0.6, label="measured ZMP y")
    _dress(ax, "y [m]")
    ax_t.plot(ts, _col(sim, "base_y"), color="tab:blue", lw=1.0, label="torso y (executed)")
    _dress(ax_t, "torso y [m]", "time [s]")
    fig.suptitle("Stepping in place with feedback (Fig. 5): reference and measured ZMP, lateral torso")
    save_figure(fig, out / "fig5_zmp_torso.png")

    window = (ts >= 4.0) & (ts <= 5.0)
    window_p = (tp >= 4.0) & (tp <= 5.0)
    fig, (ax, ax_c) = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True, constrained_layout=True)
    ax.plot(tp[window_p], _col(pattern, "base_y")[window_p], "k.-", lw=1.0, ms=4, label="generated torso y")
    ax.plot(ts[window], _col(sim, "base_y")[window], color="tab:blue", lw=1.0, label="executed torso y")
    _dress(ax, "y [m]")
    ax_c.plot(
        ts[window], 1e3 * _col(sim, "corr_y")[window], color="tab:purple", lw=1.0, label="ΔXh y (eq. 13)"
    )
    for t in np.arange(4.0, 5.0001, 0.02):
        ax_c.axvline(t, color="0.85", lw=0.6)
    _dress(ax_c, "correction [mm]", "time [s] (grey: pattern connections every 20 ms)")
    fig.suptitle("Generated vs executed torso (Fig. 6): the correction returns near zero every 20 ms")
    save_figure(fig, out / "fig6_torso_correction.png")


def plot_push(pattern: Columns, sim: Columns, path: Path, t_push: float, title: str) -> None:
    """Fig. 11: feet x, torso x, generated and measured ZMP x, and the landings, around a push."""
    tp, ts = _col(pattern, "t"), _col(sim, "t")
    fig, (ax, ax_f) = plt.subplots(
        2, 1, figsize=(11, 7), sharex=True, constrained_layout=True, gridspec_kw={"height_ratios": (2.2, 1)}
    )
    ax.plot(tp, _col(pattern, "lfoot_x"), color="tab:blue", lw=1.2, label="left foot x")
    ax.plot(tp, _col(pattern, "rfoot_x"), color="tab:red", lw=1.2, label="right foot x")
    ax.plot(tp, _col(pattern, "zmp_ref_x"), color="k", ls="--", lw=1.0, label="reference ZMP x")
    ax.plot(tp, _col(pattern, "zmp_gen_x"), color="tab:green", lw=1.0, label="generated ZMP x")
    ax.plot(ts, _col(sim, "zmp_meas_x"), color="tab:orange", lw=0.5, label="measured ZMP x")
    ax.plot(ts, _col(sim, "base_x"), color="tab:purple", lw=1.2, label="torso x (executed)")
    ax.axvline(t_push, color="0.3", lw=1.0, ls=":")
    _dress(ax, "x [m]", ncol=2)
    ax_f.plot(ts, _col(sim, "push_fx"), color="0.2", lw=1.0, label="push force x [N]")
    ax_f.set_ylabel("push [N]")
    ax_f.set_xlabel("time [s]")
    ax_f.grid(alpha=0.3)
    fig.suptitle(title)
    save_figure(fig, path)


def plot_sweep(rows: Mapping[str, Mapping[str, float]], path: Path) -> None:
    """Bar chart of the largest impulses survived, with and without adjustment."""
    names = list(rows)
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    ax.bar(
        x - 0.2, [rows[n]["with_adjustment_Ns"] for n in names], 0.4, label="with foot placement adjustment"
    )
    ax.bar(x + 0.2, [rows[n]["without_adjustment_Ns"] for n in names], 0.4, label="without")
    ax.set_xticks(x, names)
    ax.set_ylabel("largest impulse survived [N s]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    save_figure(fig, path)


def plot_realtime(figures: dict[str, Any], path: Path) -> None:
    """``realtime.png`` of a real-time run: the duration of the control periods (the longest
    of every ``period_span`` of them, 1 ms each), and the generations' latency from ``ts``
    (the longest of every ``generation_span``) against the 20 ms they have until ``tu``."""
    periods = np.asarray(figures["period_ms"])
    latency = np.asarray(figures["generation_latency_per_cycle_ms"])
    fig, axes = plt.subplots(2, 1, figsize=(11, 6), constrained_layout=True)
    axes[0].plot(np.arange(periods.size) * 1e-3 * figures["period_span"], periods, lw=0.5, color="tab:blue")
    axes[0].axhline(1.0, color="k", lw=0.8, ls="--", label="1 ms period")
    axes[0].axhline(1.5, color="tab:red", lw=0.8, ls=":", label="1.5 ms")
    p = figures["loop_period_ms"]
    axes[0].set_title(
        f"control period: median {p['median']:.3f} ms, p99 {p['p99']:.3f} ms, max {p['max']:.2f} ms, "
        f"{figures['overruns']} overruns",
        fontsize=10,
    )
    axes[0].set_xlabel("simulated time [s]")
    axes[0].set_ylabel("period [ms]")
    axes[0].set_ylim(0.0, max(3.0, min(float(periods.max(initial=1.0)) * 1.05, 100.0)))  # every overrun shown
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].grid(alpha=0.3)
    axes[1].plot(np.arange(latency.size) * figures["generation_span"], latency, ".", ms=2, color="tab:green")
    cycle_ms = figures.get("cycle_ms", 20.0)
    axes[1].axhline(cycle_ms, color="tab:red", lw=0.8, ls="--", label=f"deadline tu ({cycle_ms:g} ms)")
    g = figures["generation_latency_ms"]
    median = "-" if g["median"] is None else f"{g['median']:.2f}"
    axes[1].set_title(
        f"generation latency from ts: median {median} ms; {figures['late_generations']} of "
        f"{figures['cycles']} late (the continuation played)",
        fontsize=10,
    )
    axes[1].set_xlabel("cycle")
    axes[1].set_ylabel("latency [ms]")
    axes[1].set_ylim(0.0, max(25.0, min(float(latency.max(initial=0.0)) * 1.05, 100.0)))  # the late ones too
    axes[1].legend(loc="upper right", fontsize=8)
    axes[1].grid(alpha=0.3)
    fig.suptitle(f"Real time ({figures['worker']} worker)")
    save_figure(fig, path)
