"""The closed loop's log: one row of ``sim.csv`` per control period."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from shortcycle.simulation.backend import Observation

Array = NDArray[np.float64]


class SimLog:
    """Rows of ``sim.csv``, one per control period (world frame, SI units).

    The rows are written into preallocated arrays (twice as long when full); each
    attribute is a view of the rows so far.

    Args:
        capacity: Rows to allocate at first (the expected length of the run).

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

    def __init__(self, capacity: int = 1024) -> None:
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
            self._grow()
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
        corr, push = self.correction, self.push
        cols: dict[str, Array | list[str]] = {"t": self.t.copy()}
        for i, name in enumerate(("x", "y", "z", "qw", "qx", "qy", "qz")):
            cols[f"base_{name}"] = base[:, i]
        for i, name in enumerate(joint_names):
            cols[f"q_{name}"] = joints[:, i]
        cols["zmp_meas_x"], cols["zmp_meas_y"] = zmp[:, 0], zmp[:, 1]
        cols["fz_left"], cols["fz_right"] = fz[:, 0], fz[:, 1]
        cols["corr_x"], cols["corr_y"] = corr[:, 0], corr[:, 1]
        cols["push_fx"], cols["push_fy"], cols["push_fz"] = push[:, 0], push[:, 1], push[:, 2]
        return cols
