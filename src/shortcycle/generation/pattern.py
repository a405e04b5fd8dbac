"""The executed pattern: segments joined end to end, and its CSV form."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from shortcycle.generation.segment import Segment

Array = NDArray[np.float64]


class Pattern:
    """Segments in the order they were generated, with column access.

    Column names of :meth:`columns` are fixed (other tools read them):
    ``t``, ``com_x/y/z``, ``zmp_ref_x/y``, ``zmp_cart_x/y``,
    ``lfoot_x/y/z/yaw``, ``rfoot_x/y/z/yaw`` (sole frames, world), ``phase``.
    """

    def __init__(self, upper_joint_names: Sequence[str] = ()) -> None:
        self.segments: list[Segment] = []
        self.upper_joint_names = tuple(upper_joint_names)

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
        return cols


def write_csv(path: Path, columns: dict[str, Array | list[str]]) -> None:
    """Write named columns as CSV with a header row (floats with 9 significant digits)."""
    names = list(columns)
    n = len(columns[names[0]])
    formatted = []
    for name in names:
        col = columns[name]
        if isinstance(col, np.ndarray) and col.dtype.kind == "f":
            formatted.append([f"{v:.9g}" for v in col.tolist()])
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
