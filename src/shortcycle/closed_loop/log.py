"""The closed loop's log: one row of ``sim.csv`` per control period.

A log either keeps every row (the default), or streams them to ``sim.csv`` a block at a
time and keeps only the block being filled (:class:`SimLog` with a stream): then a run of
any length takes the same memory. The figures of ``summary.json`` are accumulated row by
row either way (:class:`LogFigures`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from shortcycle.generation.pattern import CsvStream
from shortcycle.simulation.backend import Observation

Array = NDArray[np.float64]

#: The pelvis path is measured between its positions this many rows apart (0.4 s at 1 ms):
#: a walk's length, not the sway of its steps.
PATH_ROWS = 400
#: The period after a cycle's start [s] at which the torso correction has just been absorbed
#: by the new pattern (the figure ``mean_abs_after_connection``).
AFTER_CONNECTION = 0.001


@dataclass
class LogFigures:
    """Figures of the whole log, accumulated a row at a time (SI units).

    Attributes:
        rows: Rows logged. t_first, t_last: their times [s].
        errors: Rows with a measured ZMP and a reference; their sums of squared error
            [m²] and largest error [m] per axis.
        correction_max, correction_sum: Largest and summed absolute torso correction [m]
            (over both axes); at_connection_sum, at_connection_rows: the same summed one
            period after each connection, and those rows.
        first_xy, last_xy, path: Pelvis position at the first and last row [m], and the
            length of its path sampled every :data:`PATH_ROWS` rows [m] (the summary adds the
            stretch from the last sampled point to the last row).
        cycle: The generation cycle s [s], where the connections are.
    """

    rows: int = 0
    t_first: float = 0.0
    t_last: float = 0.0
    errors: int = 0
    error_squares: list[float] = field(default_factory=lambda: [0.0, 0.0])
    error_max: list[float] = field(default_factory=lambda: [0.0, 0.0])
    correction_max: float = 0.0
    correction_sum: float = 0.0
    at_connection_sum: float = 0.0
    at_connection_rows: int = 0
    first_xy: tuple[float, float] = (0.0, 0.0)
    last_xy: tuple[float, float] = (0.0, 0.0)
    path: float = 0.0
    cycle: float = 0.02
    _path_point: tuple[float, float] | None = None

    def add(self, t: float, xy: tuple[float, float], zmp: Array, reference: Array, correction: Array) -> None:
        """One row: time [s], pelvis (x, y) [m], measured ZMP, its reference, the correction [m]."""
        if self.rows == 0:
            self.t_first, self.first_xy = t, xy
        if self.rows % PATH_ROWS == 0:
            if self._path_point is not None:
                self.path += math.dist(self._path_point, xy)
            self._path_point = xy
        self.rows += 1
        self.t_last, self.last_xy = t, xy
        ex, ey = float(zmp[0] - reference[0]), float(zmp[1] - reference[1])
        if math.isfinite(ex) and math.isfinite(ey):
            self.errors += 1
            self.error_squares[0] += ex * ex
            self.error_squares[1] += ey * ey
            self.error_max[0] = max(self.error_max[0], abs(ex))
            self.error_max[1] = max(self.error_max[1], abs(ey))
        cx, cy = abs(float(correction[0])), abs(float(correction[1]))
        self.correction_max = max(self.correction_max, cx, cy)
        self.correction_sum += cx + cy
        if abs(math.fmod(t + 1e-9, self.cycle) - (1e-9 + AFTER_CONNECTION)) <= 5e-4:
            self.at_connection_sum += cx + cy
            self.at_connection_rows += 1

    def summary(self) -> dict[str, object]:
        """``distance_walked_m``, ``displacement_m``, ``zmp_tracking_m`` and
        ``torso_correction_m`` of ``summary.json``."""
        n = self.errors
        return {
            # with the stretch since the last sampled point (where a fall moves the pelvis most)
            "distance_walked_m": self.path
            + (0.0 if self._path_point is None else math.dist(self._path_point, self.last_xy)),
            "displacement_m": math.dist(self.first_xy, self.last_xy),
            "zmp_tracking_m": {
                "rms_x": math.sqrt(self.error_squares[0] / n) if n else None,
                "rms_y": math.sqrt(self.error_squares[1] / n) if n else None,
                "max_x": self.error_max[0] if n else None,
                "max_y": self.error_max[1] if n else None,
            },
            "torso_correction_m": {
                "max": self.correction_max,
                "mean_abs_after_connection": self.at_connection_sum / (2 * self.at_connection_rows)
                if self.at_connection_rows
                else 0.0,
                "mean_abs": self.correction_sum / (2 * self.rows) if self.rows else 0.0,
            },
        }


class SimLog:
    """Rows of ``sim.csv``, one per control period (world frame, SI units).

    The rows are written into preallocated arrays (twice as long when full); each
    attribute is a view of the rows so far.

    Args:
        capacity: Rows to allocate at first (the expected length of the run); with a
            stream, the rows kept: a full block goes to the stream and the log starts afresh.
        stream: Where to stream the rows (``sim.csv``), or None to keep them all.
        joint_names: The joints' names, for the stream's columns.
        cycle: The generation cycle s [s] (for :class:`LogFigures`).

    Attributes:
        t: Time [s], shape (rows,).
        base: Measured pelvis position [m] and quaternion **w first**, shape (rows, 7).
        joints: Measured joint angles [rad], shape (rows, n).
        zmp: Measured ZMP [m] (NaN: no foot loaded), shape (rows, 2).
        fz: Vertical ground reaction force on the left and right sole [N], shape (rows, 2).
        correction: Torso correction [m], shape (rows, 2).
        push: Push on the torso [N], shape (rows, 3).
        zmp_reference: ZMP reference of the feedback [m], shape (rows, 2).
    """

    def __init__(
        self,
        capacity: int = 1024,
        stream: CsvStream | None = None,
        joint_names: tuple[str, ...] = (),
        cycle: float = 0.02,
    ) -> None:
        self.stream, self.joint_names = stream, joint_names
        #: Figures of every row logged (streamed ones too).
        self.figures = LogFigures(cycle=cycle)
        self._rows = 0
        self._t = np.empty(max(1, capacity))
        self._base = np.empty((self._t.shape[0], 7))
        self._joints: Array | None = None  # its width is known at the first row
        self._zmp = np.empty((self._t.shape[0], 2))
        self._fz = np.empty((self._t.shape[0], 2))
        self._correction = np.empty((self._t.shape[0], 2))
        self._push = np.empty((self._t.shape[0], 3))
        self._zmp_reference = np.empty((self._t.shape[0], 2))

    def __len__(self) -> int:
        return self._rows

    def add(self, obs: Observation, zmp: Array, correction: Array, push: Array, reference: Array) -> None:
        """One control period: what was measured (base pose quaternion w first), the measured
        ZMP [m] (NaN: no foot loaded), the torso correction [m], the push [N], the ZMP
        reference [m]."""
        i = self._rows
        if self._joints is None:
            self._joints = np.empty((self._t.shape[0], obs.joint_positions.shape[0]))
        elif i == self._t.shape[0]:
            if self.stream is None:
                self._grow()
            else:
                self.flush()
                i = 0
        self._t[i] = obs.t
        base = self._base[i]
        base[:3] = obs.base_position
        base[3:] = obs.base_quaternion
        self._joints[i] = obs.joint_positions
        self._zmp[i] = zmp
        self._fz[i] = obs.sole_force[:, 2]
        self._correction[i] = correction
        self._push[i] = push
        self._zmp_reference[i] = reference
        self._rows = i + 1
        position = obs.base_position
        self.figures.add(obs.t, (float(position[0]), float(position[1])), zmp, reference, correction)

    def flush(self) -> None:
        """With a stream: write the rows kept and start afresh."""
        if self.stream is not None and self._rows:
            self.stream.write(self.columns(self.joint_names))
            self._rows = 0

    def finish(self) -> None:
        """With a stream: write what is left and close it."""
        if self.stream is not None:
            self.flush()
            self.stream.close()

    def _grow(self) -> None:
        """Twice the room."""
        for name in ("_t", "_base", "_joints", "_zmp", "_fz", "_correction", "_push", "_zmp_reference"):
            old = getattr(self, name)
            new = np.empty((2 * old.shape[0], *old.shape[1:]))
            new[: old.shape[0]] = old
            setattr(self, name, new)

    @property
    def t(self) -> Array:
        return self._t[: self._rows]

    @property
    def base(self) -> Array:
        return self._base[: self._rows]

    @property
    def joints(self) -> Array:
        return self._joints[: self._rows] if self._joints is not None else np.empty((0, 0))

    @property
    def zmp(self) -> Array:
        return self._zmp[: self._rows]

    @property
    def fz(self) -> Array:
        return self._fz[: self._rows]

    @property
    def correction(self) -> Array:
        return self._correction[: self._rows]

    @property
    def push(self) -> Array:
        return self._push[: self._rows]

    @property
    def zmp_reference(self) -> Array:
        return self._zmp_reference[: self._rows]

    def columns(self, joint_names: tuple[str, ...]) -> dict[str, Array | list[str]]:
        """The log as ``sim.csv`` columns (names fixed)."""
        base, joints, zmp, fz = self.base, self.joints, self.zmp, self.fz
        corr, push, reference = self.correction, self.push, self.zmp_reference
        cols: dict[str, Array | list[str]] = {"t": self.t.copy()}
        for i, name in enumerate(("x", "y", "z", "qw", "qx", "qy", "qz")):
            cols[f"base_{name}"] = base[:, i]
        for i, name in enumerate(joint_names):
            cols[f"q_{name}"] = joints[:, i]
        cols["zmp_meas_x"], cols["zmp_meas_y"] = zmp[:, 0], zmp[:, 1]
        cols["zmp_ref_x"], cols["zmp_ref_y"] = reference[:, 0], reference[:, 1]
        cols["fz_left"], cols["fz_right"] = fz[:, 0], fz[:, 1]
        cols["corr_x"], cols["corr_y"] = corr[:, 0], corr[:, 1]
        cols["push_fx"], cols["push_fy"], cols["push_fz"] = push[:, 0], push[:, 1], push[:, 2]
        return cols
