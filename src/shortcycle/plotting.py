"""Figures in the style of the paper: positions against time."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
Columns = Mapping[str, "Array | list[str]"]


def _col(columns: Columns, name: str) -> Array:
    return np.asarray(columns[name], dtype=float)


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
    fig.savefig(path, dpi=110)
    plt.close(fig)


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
        axis.axvline(t_change, color="tab:purple", lw=1.5, label="command changes" if axis is ax else None)
        axis.grid(alpha=0.3)
    ax.plot(t, _col(columns, "lfoot_x"), color="tab:blue", lw=1.2, label="left foot")
    ax.plot(t, _col(columns, "rfoot_x"), color="tab:red", lw=1.2, label="right foot")
    ax.plot(t, _col(columns, "zmp_ref_x"), color="k", lw=1.2, ls="--", label="reference ZMP")
    ax.plot(t, _col(columns, "zmp_gen_x"), color="tab:green", lw=1.0, label="generated ZMP (multibody)")
    ax.plot(
        t,
        _col(columns, "landing_cmd_x"),
        color="tab:orange",
        lw=0.0,
        marker=".",
        ms=2,
        label="commanded landing",
    )
    ax.plot(
        t,
        _col(columns, "landing_adj_x"),
        color="tab:brown",
        lw=0.0,
        marker=".",
        ms=2,
        label="landing (adjusted)",
    )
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
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_walk(pattern: Columns, sim: Columns, out: Path) -> None:
    """The plots of a closed-loop run: ``zmp.png``, ``torso.png``, ``feet.png``."""
    tp, ts = _col(pattern, "t"), _col(sim, "t")
    fig, axes = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True, constrained_layout=True)
    for ax, axis in zip(axes, "xy", strict=True):
        ax.plot(ts, _col(sim, f"zmp_meas_{axis}"), color="tab:red", lw=0.6, label="measured ZMP (sole sensors)")
        ax.plot(tp, _col(pattern, f"zmp_gen_{axis}"), color="k", lw=1.0, label="reference ZMP (generator, Fig. 3 i)")
        ax.set_ylabel(f"{axis} [m]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[1].set_xlabel("time [s]")
    fig.suptitle("ZMP: reference and measured")
    fig.savefig(out / "zmp.png", dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(3, 1, figsize=(11, 8), sharex=True, constrained_layout=True)
    for ax, axis in zip(axes[:2], "xy", strict=True):
        ax.plot(tp, _col(pattern, f"base_{axis}"), color="k", lw=1.0, label="generated torso")
        ax.plot(ts, _col(sim, f"base_{axis}"), color="tab:blue", lw=0.8, label="executed torso (simulated)")
        ax.set_ylabel(f"{axis} [m]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[2].plot(ts, 1e3 * _col(sim, "corr_x"), lw=0.8, label="ΔXh x")
    axes[2].plot(ts, 1e3 * _col(sim, "corr_y"), lw=0.8, label="ΔXh y")
    axes[2].set_ylabel("feedback torso correction [mm]")
    axes[2].set_xlabel("time [s]")
    axes[2].legend(loc="best", fontsize=8)
    axes[2].grid(alpha=0.3)
    fig.suptitle("Torso: generated and executed, and the feedback correction (eq. 13)")
    fig.savefig(out / "torso.png", dpi=110)
    plt.close(fig)

    fig, (ax_t, ax_top) = plt.subplots(1, 2, figsize=(12, 5), constrained_layout=True,
                                       gridspec_kw={"width_ratios": (1.6, 1)})
    for foot, color in (("lfoot", "tab:blue"), ("rfoot", "tab:red")):
        ax_t.plot(tp, _col(pattern, f"{foot}_x"), color=color, lw=1.0, label=f"{foot} x")
        ax_t.plot(tp, _col(pattern, f"{foot}_y"), color=color, lw=1.0, ls="--", label=f"{foot} y")
        x, y, z = _col(pattern, f"{foot}_x"), _col(pattern, f"{foot}_y"), _col(pattern, f"{foot}_z")
        ax_top.plot(x[z <= 1e-9], y[z <= 1e-9], ".", color=color, ms=2)
    ax_top.plot(_col(sim, "base_x"), _col(sim, "base_y"), color="k", lw=0.8, label="pelvis (simulated)")
    ax_t.set_xlabel("time [s]")
    ax_t.set_ylabel("[m]")
    ax_t.legend(loc="best", fontsize=8, ncol=2)
    ax_t.grid(alpha=0.3)
    ax_top.set_aspect("equal", adjustable="datalim")
    ax_top.set_xlabel("x [m]")
    ax_top.set_ylabel("y [m]")
    ax_top.legend(loc="best", fontsize=8)
    ax_top.grid(alpha=0.3)
    fig.suptitle("Feet (generated) and the simulated pelvis seen from above")
    fig.savefig(out / "feet.png", dpi=110)
    plt.close(fig)
