"""Small builders shared by the tests."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from shortcycle.closed_loop import worker as wk
from shortcycle.footsteps.commands import FootstepCommand
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.generation.pattern import read_csv
from shortcycle.parameters import GaitParameters
from shortcycle.robot.model import RobotModel
from shortcycle.scenario_library import straight_footsteps


def forward_command(n: int = 10, length: float = 0.2) -> FootstepCommand:
    """``n`` steps of ``length`` forward, then the closing step."""
    return FootstepCommand(straight_footsteps(n, length, GaitParameters()))


def write_stand(path, duration: float, name: str | None = None):
    """A scenario file at ``path`` that stands for ``duration`` [s] (named ``name`` if given);
    returns ``path``."""
    head = "" if name is None else f'name = "{name}"\n'
    path.write_text(f'{head}duration = {duration}\n[[command]]\nt = 0.0\ntype = "stop"\n')
    return path


def footsteps_source(steps: list[Footstep]):
    """A footstep source that hands out ``steps`` in order, then nothing."""

    def source(taken, feet, last_swing):
        return steps[taken] if taken < len(steps) else None

    return source


def side_by_side(spacing: float = 0.19) -> dict[Side, Pose2D]:
    """Both soles at x = 0, ``spacing`` apart."""
    return {Side.LEFT: Pose2D(0.0, spacing / 2), Side.RIGHT: Pose2D(0.0, -spacing / 2)}


def zmp_from_csv(path, robot: RobotModel) -> np.ndarray:
    """Multibody ZMP recomputed from the commanded base pose and joint angles of a
    pattern.csv: central differences with pinocchio's `difference`, one RNEA per
    sample, the floor wrench moved to the world origin."""
    columns = read_csv(path)
    n = len(columns["t"])
    q = np.zeros((n, robot.nq))
    q[:, 0], q[:, 1], q[:, 2] = columns["base_x"], columns["base_y"], columns["base_z"]
    q[:, 3], q[:, 4], q[:, 5], q[:, 6] = (
        columns["base_qx"],
        columns["base_qy"],
        columns["base_qz"],
        columns["base_qw"],
    )
    for name in robot.joint_names:
        q[:, robot.model.idx_qs[robot.model.getJointId(name)]] = columns[f"q_{name}"]
    T = 0.01
    zmp = np.full((n, 2), np.nan)
    for k in range(1, n - 1):
        back = pin.difference(robot.model, q[k - 1], q[k])
        ahead = pin.difference(robot.model, q[k], q[k + 1])
        v = (back + ahead) / (2 * T)
        a = (ahead - back) / T**2
        tau = pin.rnea(robot.model, robot.data, q[k], v, a)
        placement = pin.SE3(pin.Quaternion(q[k, 3:7]).toRotationMatrix(), q[k, :3])
        wrench = placement.act(pin.Force(tau[:3], tau[3:6]))  # base frame -> world frame at the origin
        zmp[k] = (-wrench.angular[1] / wrench.linear[2], wrench.angular[0] / wrench.linear[2])
    return zmp


def open_loop_walk(table, cycles: int, steps: int = 2) -> dict[str, np.ndarray]:
    """The generator alone through ``steps`` steps forward for ``cycles`` cycles: sample
    times, generated ZMP (Fig. 3 (i)), base poses and joint angles, stacked over time."""
    from shortcycle.generation.generator import PatternGenerator

    gen = PatternGenerator(table=table)
    gen.submit(forward_command(steps))
    segments = [gen.cycle() for _ in range(cycles)]
    return {
        "t": np.concatenate([s.t for s in segments]),
        "zmp": np.vstack([s.zmp_gen for s in segments]),
        "base": np.vstack([s.base_pose for s in segments]),
        "joints": np.vstack([s.joints for s in segments]),
    }


class SyncWorker:  # a generation worker for closed_loop/realtime.py, deterministic
    """Serves each request when it is submitted; the results of the tickets in ``hold``
    arrive only with the next request (after their ``tu``: late)."""

    #: What of a held ticket arrives late.
    late_kinds: tuple[str, ...] = ("result",)

    def __init__(self, planner: wk.Planner, hold: tuple[int, ...] = ()) -> None:
        self.planner, self.hold = planner, set(hold)
        self.arrivals: list[wk.Arrival] = []
        self.held: list[wk.Arrival] = []

    def submit(self, request: wk.Request) -> None:
        self.arrivals.extend(self.held)
        self.held = []
        for arrival in self.planner.serve(request):
            late = arrival.kind in self.late_kinds and request.ticket in self.hold
            (self.held if late else self.arrivals).append(arrival)

    def poll(self) -> wk.Arrival | None:
        return self.arrivals.pop(0) if self.arrivals else None

    def close(self) -> None:
        pass


class LateWorker(SyncWorker):
    """:class:`SyncWorker` whose held tickets are late altogether: their current cycle joined
    to the new one comes after ``tu`` too, as it does when a generation is slow (it is sent
    just before the result)."""

    late_kinds: tuple[str, ...] = ("result", "joined")
