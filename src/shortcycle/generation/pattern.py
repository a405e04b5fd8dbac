"""The executed pattern: segments joined end to end, and its CSV form."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from shortcycle.exceptions import InputError
from shortcycle.generation.segment import Segment

Array = NDArray[np.float64]


class Pattern:
    """Segments in the order they were generated, with column access.

    Column names of :meth:`columns` are fixed (other tools read them):
    ``t``, ``com_x/y/z``, ``zmp_ref_x/y``, ``zmp_cart_x/y``,
    ``lfoot_x/y/z/yaw``, ``rfoot_x/y/z/yaw`` (sole frames, world), ``phase``;
    with a whole-body model also ``base_x/y/z``, ``base_qw/qx/qy/qz`` (pelvis
    pose, world, quaternion w first), ``q_<JOINT>`` for every joint of the
    URDF, ``zmp_gen_x/y`` (Fig. 3 (i)), ``zmp_main_x/y`` (Fig. 3 (f), before
    the correction) and ``gen_corr_x/y`` (ΔQh of Fig. 3 (g)).
    """

    def __init__(self, joint_names: Sequence[str] = ()) -> None:
        self.segments: list[Segment] = []
        self.joint_names = tuple(joint_names)

    def append(self, segment: Segment) -> None:
        """Add the next segment."""
        self.segments.append(segment)

    def __len__(self) -> int:
        return sum(len(s) for s in self.segments)

    def stack(self, name: str) -> Array:
        """One segment field of every sample, concatenated along time."""
        return np.concatenate([getattr(s, name) for s in self.segments], axis=0)

    def columns(self) -> dict[str, Array | list[str]]:
        """The pattern as named columns, one row per sample."""
        com = self.stack("com")
        zmp_ref = self.stack("zmp_ref")
        zmp_cart = self.stack("zmp_cart")
        feet = self.stack("feet")
        cols: dict[str, Array | list[str]] = {"t": self.stack("t")}
        for i, axis in enumerate("xyz"):
            cols[f"com_{axis}"] = com[:, i]
        for i, axis in enumerate("xy"):
            cols[f"zmp_ref_{axis}"] = zmp_ref[:, i]
        for i, axis in enumerate("xy"):
            cols[f"zmp_cart_{axis}"] = zmp_cart[:, i]
        for j, foot in enumerate(("lfoot", "rfoot")):
            for i, axis in enumerate(("x", "y", "z", "yaw")):
                cols[f"{foot}_{axis}"] = feet[:, j, i]
        cols["phase"] = [p for s in self.segments for p in s.phase]
        if self.segments and self.segments[0].base_pose is not None:
            base = self.stack("base_pose")
            for i, name in enumerate(("x", "y", "z", "qw", "qx", "qy", "qz")):
                cols[f"base_{name}"] = base[:, i]
            joints = self.stack("joints")
            if len(self.joint_names) != joints.shape[1]:
                raise InputError(
                    "joint_names",
                    f"{joints.shape[1]} joints in the pattern, {len(self.joint_names)} names given",
                )
            for i, name in enumerate(self.joint_names):
                cols[f"q_{name}"] = joints[:, i]
            for field, prefix in (
                ("zmp_gen", "zmp_gen"),
                ("zmp_main", "zmp_main"),
                ("correction", "gen_corr"),
            ):
                values = self.stack(field)
                cols[f"{prefix}_x"], cols[f"{prefix}_y"] = values[:, 0], values[:, 1]
        return cols


def write_csv(path: Path, columns: dict[str, Array | list[str]]) -> None:
    """Write named columns as CSV with a header row (floats with 12 significant digits, enough
    to recompute accelerations from positions by finite differences; an empty cell where a
    value is not finite, e.g. the measured ZMP when no foot is loaded)."""
    names = list(columns)
    n = len(columns[names[0]])
    formatted = []
    for name in names:
        col = columns[name]
        if isinstance(col, np.ndarray) and col.dtype.kind == "f":
            formatted.append([f"{v:.12g}" if math.isfinite(v) else "" for v in col.tolist()])
        else:
            formatted.append([str(v) for v in col])
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(names)
        for i in range(n):
            writer.writerow([col[i] for col in formatted])


def read_csv(path: Path) -> dict[str, Array | list[str]]:
    """Read a CSV written by :func:`write_csv`; numeric columns become float arrays."""
    with open(path, newline="") as fh:
        reader = csv.reader(fh)
        names = next(reader)
        rows = list(reader)
    out: dict[str, Array | list[str]] = {}
    for j, name in enumerate(names):
        values = [row[j] for row in rows]
        try:
            out[name] = np.array([float(v) if v != "" else np.nan for v in values])
        except ValueError:
            out[name] = values
    return out
