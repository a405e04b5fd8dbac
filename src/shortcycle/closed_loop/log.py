"""The closed loop's log: one row of ``sim.csv`` per control period."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from shortcycle.simulation.backend import Observation

Array = NDArray[np.float64]


@dataclass
class SimLog:
    """Rows of ``sim.csv``, one per control period (world frame, SI units)."""

    t: list[float] = field(default_factory=list)
    base: list[Array] = field(default_factory=list)
    joints: list[Array] = field(default_factory=list)
    zmp: list[Array] = field(default_factory=list)
    fz: list[tuple[float, float]] = field(default_factory=list)
    correction: list[Array] = field(default_factory=list)
    push: list[Array] = field(default_factory=list)
    zmp_reference: list[Array] = field(default_factory=list)

    def add(self, obs: Observation, zmp: Array, correction: Array, push: Array, reference: Array) -> None:
        """One control period: what was measured (base pose quaternion w first), the measured
        ZMP [m] (NaN: no foot loaded), the torso correction [m], the push [N], the ZMP
        reference [m]."""
        self.t.append(obs.t)
        self.base.append(np.concatenate([obs.base_position, obs.base_quaternion]))
        self.joints.append(obs.joint_positions)
        self.zmp.append(zmp)
        self.fz.append((float(obs.sole_force[0, 2]), float(obs.sole_force[1, 2])))
        self.correction.append(correction.copy())
        self.push.append(push)
        self.zmp_reference.append(reference)

    def columns(self, joint_names: tuple[str, ...]) -> dict[str, Array | list[str]]:
        """The log as ``sim.csv`` columns (names fixed)."""
        base = np.array(self.base)
        joints = np.array(self.joints)
        zmp = np.array(self.zmp)
        fz = np.array(self.fz)
        corr = np.array(self.correction)
        push = np.array(self.push)
        cols: dict[str, Array | list[str]] = {"t": np.array(self.t)}
        for i, name in enumerate(("x", "y", "z", "qw", "qx", "qy", "qz")):
            cols[f"base_{name}"] = base[:, i]
        for i, name in enumerate(joint_names):
            cols[f"q_{name}"] = joints[:, i]
        cols["zmp_meas_x"], cols["zmp_meas_y"] = zmp[:, 0], zmp[:, 1]
        cols["fz_left"], cols["fz_right"] = fz[:, 0], fz[:, 1]
        cols["corr_x"], cols["corr_y"] = corr[:, 0], corr[:, 1]
        cols["push_fx"], cols["push_fy"], cols["push_fz"] = push[:, 0], push[:, 1], push[:, 2]
        return cols
