"""The executed pattern: segments joined end to end, and its CSV form."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from shortcycle.exceptions import InputError
from shortcycle.generation.segment import Segment

Array = NDArray[np.float64]

#: Rows of a streamed CSV kept for the plots, at most (:attr:`CsvStream.sample`).
SAMPLE_ROWS = 40_000


class Pattern:
    """Segments in the order they were generated, with column access.

    Column names of :meth:`columns` are fixed (other tools read them):
    ``t``, ``com_x/y/z``, ``zmp_ref_x/y``, ``zmp_cart_x/y``,
    ``lfoot_x/y/z/yaw``, ``rfoot_x/y/z/yaw`` (sole frames, world), ``phase``;
    with a whole-body model also ``base_x/y/z``, ``base_qw/qx/qy/qz`` (pelvis
    pose, world, quaternion w first), ``q_<JOINT>`` for every joint of the
    URDF, ``zmp_gen_x/y`` (Fig. 3 (i)), ``zmp_main_x/y`` (Fig. 3 (f), before
    the correction) and ``gen_corr_x/y`` (ΔQh of Fig. 3 (g)); ``lfoot_cmd_x/y/yaw``,
    ``rfoot_cmd_x/y/yaw``: the landing the upper layer commanded for each foot's next step
    (before the adjustment, the region and the limits; the foot's pose where it has none).

    Args:
        joint_names: The joints' names, for the columns.
        stream: Where to stream the pattern (``pattern.csv``) as it grows, ``keep`` segments
            at a time; the pattern then holds only the segments not yet written (a run of
            any length takes the same memory). None: it keeps every segment.
        keep: Segments kept before they go to the stream.
    """

    def __init__(
        self, joint_names: Sequence[str] = (), stream: CsvStream | None = None, keep: int = 500
    ) -> None:
        self.segments: list[Segment] = []
        self.joint_names = tuple(joint_names)
        self.stream, self.keep = stream, keep

    def append(self, segment: Segment) -> None:
        """Add the next segment."""
        self.segments.append(segment)
        if self.stream is not None and len(self.segments) >= self.keep:
            self.flush()

    def flush(self) -> None:
        """With a stream: write the segments kept and forget them."""
        if self.stream is not None and self.segments:
            self.stream.write(self.columns())
            self.segments.clear()

    def finish(self) -> None:
        """With a stream: write what is left and close it."""
        if self.stream is not None:
            self.flush()
            self.stream.close()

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
        if self.segments and self.segments[0].landings is not None:
            landings = self.stack("landings")
            for j, foot in enumerate(("lfoot", "rfoot")):
                for i, axis in enumerate(("x", "y", "yaw")):
                    cols[f"{foot}_cmd_{axis}"] = landings[:, j, i]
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
    value is not finite, e.g. the measured ZMP when no foot is loaded), as :mod:`csv`'s
    writer writes them (its quoting, its ``\\r\\n`` line ends)."""
    names = list(columns)
    with open(path, "w", newline="") as fh:
        csv.writer(fh).writerow(names)
        fh.writelines(_lines([columns[name] for name in names]))


def _lines(columns: Sequence[Array | list[str]]) -> list[str]:
    """The CSV lines of the rows of ``columns`` (of one length), each formatted by one
    ``%`` of a line of cell formats: about three times as fast as :mod:`csv`'s writer on
    cells formatted one by one (a walk of 30 s logs 30 000 rows of 63 columns)."""
    if len(columns) == 1:  # csv writes a lone empty cell as "": its writer, then
        buffer = io.StringIO(newline="")
        csv.writer(buffer).writerows([cell] for cell in _cells(columns[0]))
        return buffer.getvalue().splitlines(keepends=True)
    formats, values = [], []
    for column in columns:
        if _is_float(column) and bool(np.isfinite(column).all()):
            formats.append("%.12g")  # as f"{v:.12g}" formats v
            values.append(column.tolist())  # type: ignore[union-attr]
        else:
            formats.append("%s")
            values.append([_quoted(cell) for cell in _cells(column)])
    line = ",".join(formats) + "\r\n"
    return [line % row for row in zip(*values, strict=True)]


def _quoted(cell: str) -> str:
    """``cell`` as :mod:`csv`'s writer writes it by default: in double quotes, its own doubled,
    if it holds a comma, a double quote or a line break."""
    if any(c in cell for c in ',"\r\n'):
        return '"' + cell.replace('"', '""') + '"'
    return cell


def _cells(column: Array | list[str]) -> list[str]:
    """The CSV cells of a column: floats with 12 significant digits, empty where not
    finite; anything else as text."""
    if _is_float(column):
        return [f"{v:.12g}" if math.isfinite(v) else "" for v in column.tolist()]  # type: ignore[union-attr]
    return [str(v) for v in column]


class CsvStream:
    """A CSV file written a block of rows at a time, as a run goes (:func:`write_csv`'s
    format; every block must have the columns of the first).

    A block is appended to a binary spool beside the file at once (tens of microseconds:
    a loop can stream without pausing); :meth:`close` turns the spool into the CSV a chunk
    of rows at a time (formatting the numbers takes about 10 us a row of 60 columns, which
    no control period could spare) and removes it, keeping every k-th row, at most
    ``sample_rows`` of them, in :attr:`sample` (for the plots: the file need not be read
    back). Memory stays bounded either way.

    Args:
        path: The CSV file, written when the stream is closed.
        sample_rows: The most rows :attr:`sample` keeps.
    """

    #: Rows formatted at a time when the spool becomes the CSV.
    CHUNK = 10_000

    def __init__(self, path: Path, sample_rows: int = SAMPLE_ROWS) -> None:
        self.path = Path(path)
        self.spool = self.path.with_name(f".{self.path.name}.spool")
        self.names: list[str] | None = None
        self.rows = 0
        self.sample_rows = max(1, sample_rows)
        #: After :meth:`close`: every k-th row from the first, at most ``sample_rows`` of them,
        #: the columns as they were written to the stream (numbers unrounded, where the file
        #: has 12 digits and an empty cell, read as NaN, for a number not finite; text as
        #: text, even where :func:`read_csv` would read it as numbers).
        self.sample: dict[str, Array | list[str]] = {}
        self._labels: dict[str, list[str]] = {}  # per text column, the texts met, by code
        self._file: Any = None

    def write(self, columns: dict[str, Array | list[str]]) -> None:
        """Append the rows of ``columns`` (the same names, in the same order, every time)."""
        names = list(columns)
        if self.names is None:
            self.names = names
            self._labels = {n: [] for n in names if not _is_float(columns[n])}
            self._file = open(self.spool, "wb")  # closed by close()
        elif names != self.names:
            raise InputError("columns", f"a block of {self.path.name} has other columns than the first")
        block = np.empty((len(columns[names[0]]), len(names)))
        for j, name in enumerate(names):
            col = columns[name]
            if name in self._labels:
                labels = self._labels[name]
                codes = []
                for value in col:
                    text = str(value)
                    if text not in labels:
                        labels.append(text)
                    codes.append(labels.index(text))
                block[:, j] = codes
            else:
                block[:, j] = col
        block.tofile(self._file)
        self.rows += block.shape[0]

    def close(self) -> None:
        """Write the CSV from the spool, a chunk at a time, keep its :attr:`sample`, and remove
        the spool (a stream that got no block writes nothing)."""
        if self._file is None or self.names is None:
            return
        self._file.close()
        self._file = None
        names, width = self.names, len(self.names)
        every = max(1, -(-self.rows // self.sample_rows))
        kept: list[Array] = []
        with open(self.path, "w", newline="") as fh, open(self.spool, "rb") as spool:
            csv.writer(fh).writerow(names)
            first = 0  # the row the chunk begins with
            while True:
                block = np.fromfile(spool, count=self.CHUNK * width)
                if not block.size:
                    break
                block = block.reshape(-1, width)
                kept.append(block[(-first) % every :: every])
                first += block.shape[0]
                fh.writelines(_lines([self._column(block[:, j], name) for j, name in enumerate(names)]))
        self.spool.unlink()
        rows = np.concatenate(kept) if kept else np.empty((0, width))
        self.sample = {name: self._column(rows[:, j], name) for j, name in enumerate(names)}

    def _column(self, values: Array, name: str) -> Array | list[str]:
        """A column of the spool: its texts for a text column, else its numbers."""
        if name in self._labels:
            labels = self._labels[name]
            return [labels[int(c)] for c in values.tolist()]
        return np.ascontiguousarray(values)

    def __enter__(self) -> CsvStream:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _is_float(column: Array | list[str]) -> bool:
    return isinstance(column, np.ndarray) and column.dtype.kind == "f"


def read_csv(
    path: Path, columns: Sequence[str] | None = None, every: int = 1
) -> dict[str, Array | list[str]]:
    """Read a CSV written by :func:`write_csv`; numeric columns become float arrays.

    Args:
        columns: Only these columns (all by default).
        every: Only every ``every``-th row, from the first (a long run's log, decimated for
            a plot, in bounded memory).
    """
    with open(path, newline="") as fh:
        reader = csv.reader(fh)
        names = next(reader)
        wanted = names if columns is None else [n for n in columns if n in names]
        index = [names.index(n) for n in wanted]
        kept: list[list[str]] = [[] for _ in wanted]
        for i, row in enumerate(reader):
            if i % every == 0:
                for values, j in zip(kept, index, strict=True):
                    values.append(row[j])
    out: dict[str, Array | list[str]] = {}
    for name, values in zip(wanted, kept, strict=True):
        try:
            out[name] = np.array([float(v) if v != "" else np.nan for v in values])
        except ValueError:
            out[name] = values
    return out
