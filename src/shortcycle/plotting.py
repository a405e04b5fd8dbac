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
