"""The MuJoCo backend: a robot simulated at 1 ms."""

from __future__ import annotations

import collections
import copy
import dataclasses
import math

import mujoco
import numpy as np
from numba import njit
from numpy.typing import NDArray

from shortcycle.exceptions import InputError
from shortcycle.footsteps.footstep import Side
from shortcycle.robot.description import RobotDescription
from shortcycle.robot.robot_file import JVRC1
from shortcycle.simulation.backend import JointCommand, Observation
from shortcycle.simulation.perturbation import Perturbation, apply_to_model
from shortcycle.simulation.scene import (
    PUSH_SITE,
    SOLE_SITE,
    SceneParameters,
    build_scene,
    joint_addresses,
)

Array = NDArray[np.float64]

#: No feed-forward torques.
_NO_TORQUES = np.zeros(0)


@njit(cache=True)
def _targets(
    ctrl: Array,
    act: NDArray[np.intp],
    positions: Array,
    velocities: Array,
    torques: Array,
    lead: Array,
    compliance: Array,
) -> bool:
    """The servos' targets ``ctrl[act] = positions + lead velocities (+ compliance
    torques)`` [rad] (``torques`` empty: none); False, and nothing set, if the command is
    not finite (its feed-forward torques too)."""
    n = positions.shape[0]
    total = 0.0
    for k in range(n):
        total += positions[k] + velocities[k]
    for k in range(torques.shape[0]):
        total += torques[k]
    if not math.isfinite(total):
        return False
    for k in range(n):
        target = positions[k] + lead[k] * velocities[k]
        if torques.shape[0]:
            target += compliance[k] * torques[k]
        ctrl[act[k]] = target
    return True


@njit(cache=True)
def _gather(
    qpos: Array,
    qvel: Array,
    sensordata: Array,
    site_xmat: Array,
    site_xpos: Array,
    pose_rows: NDArray[np.intp],
    qvel_rows: NDArray[np.intp],
    sensor_rows: NDArray[np.intp],
    xmat_rows: NDArray[np.intp],
    xpos_rows: NDArray[np.intp],
    out: Array,
) -> None:
    """One observation into ``out`` (the layout of :func:`_observation`): the pose rows of
    ``qpos``, the joint rates, the sole wrenches (minus what the sensors report in their site
    frames, turned into the world frame by the sites' rotations ``site_xmat``, and as
    reported), the gyro, the accelerometer and the soles' positions."""
    k = 0
    for r in pose_rows:
        out[k] = qpos[r]
        k += 1
    for r in qvel_rows:
        out[k] = qvel[r]
        k += 1
    world, local = k, k + 18
    for side in range(2):
        for kind in range(2):  # force, torque: the sensor's reading, (x, y, z) in its frame
            base, row = 6 * side + 3 * kind, 6 * kind + 3 * side  # in the sensors, in out
            for i in range(3):
                total = 0.0
                for j in range(3):
                    total += site_xmat[xmat_rows[9 * side + 3 * i + j]] * sensordata[sensor_rows[base + j]]
                out[world + row + i] = -total
                out[local + 6 + row + i] = -sensordata[sensor_rows[base + i]]
    for i in range(6):
        out[world + 12 + i] = site_xpos[xpos_rows[i]]
    for i in range(6):  # gyro, accelerometer
        out[local + i] = sensordata[sensor_rows[12 + i]]


def _observation(t: float, values: Array, n: int) -> Observation:
    """The :class:`Observation` of the values :func:`_gather` wrote for ``n`` joints: base
    position, quaternion, joints, joint rates, world sole forces, torques, sole positions,
    gyro, accelerometer, local sole forces, torques (views of ``values``)."""
    j = 7 + 2 * n
    return Observation(
        t=t,
        base_position=values[:3],
        base_quaternion=values[3:7],
        joint_positions=values[7 : 7 + n],
        joint_velocities=values[7 + n : j],
        sole_force=values[j : j + 6].reshape(2, 3),
        sole_torque=values[j + 6 : j + 12].reshape(2, 3),
        sole_position=values[j + 12 : j + 18].reshape(2, 3),
        gyro=values[j + 18 : j + 21],
        accelerometer=values[j + 21 : j + 24],
        sole_force_local=values[j + 24 : j + 30].reshape(2, 3),
        sole_torque_local=values[j + 30 : j + 36].reshape(2, 3),
    )


def _warm_up() -> None:
    """Call the step's kernels once with its types (feed-forward torques a read-only row, or
    none), so that the first period does not load them from numba's cache."""
    ctrl, act, x = np.zeros(1), np.zeros(1, dtype=np.intp), np.zeros(1)
    row = np.zeros(1)
    row.setflags(write=False)
    for torques in (row, _NO_TORQUES):
        _targets(ctrl, act, x, x, torques, x, x)
    _count_torques(x, act, x, np.zeros(1, dtype=np.int64), np.zeros(1))
    rows = np.zeros(18, dtype=np.intp)
    _gather(x, x, x, x, x, rows[:1], rows[:1], rows, rows, rows, np.zeros(1 + 1 + 36))


@njit(cache=True)
def _count_torques(
    force: Array, act: NDArray[np.intp], at_limit: Array, periods_at_limit: NDArray[np.int64], peak: Array
) -> None:
    """One period of the servos' torques ``force[act]`` [N m]: the periods at their limit
    and the peak of each, counted in place."""
    for k in range(act.shape[0]):
        torque = abs(force[act[k]])
        if torque >= at_limit[k]:
            periods_at_limit[k] += 1
        if torque > peak[k]:
            peak[k] = torque


class MujocoBackend:
    """Position servos with velocity and torque feed-forward on every joint of a simulated
    robot, within its torque limits.

    A position actuator exerts ``kp (ctrl - q) - kv q̇``. The command sent is
    ``ctrl = q_des + (kv / kp) q̇_des + τ_ff / kp``, so the actuator exerts
    ``kp (q_des - q) + kv (q̇_des - q̇) + τ_ff``: the servo and the feed-forward torque in one
    force, which MuJoCo clamps to the joint's torque limit (the damping stays implicit in
    the integrator). The periods an actuator spent at its limit are counted
    (:meth:`torque_limit_report`). The encoders and the pelvis pose are read after the step;
    the sole force/torque sensors, the IMU and the soles' positions are those MuJoCo computed
    during it, at the state before it: 1 ms older, as a real robot's sensors may be.

    Args:
        description: The robot.
        joint_names: Joint order of commands and observations (the robot model's).
        params: Scene physics.
        visual_meshes: Folder of visual meshes to add for rendering (see :func:`build_scene`).
    """

    def __init__(
        self,
        description: RobotDescription = JVRC1,
        joint_names: tuple[str, ...] | None = None,
        params: SceneParameters | None = None,
        visual_meshes: str | None = None,
        perturbation: Perturbation | None = None,
    ) -> None:
        self.description = description
        self.perturbation = perturbation or Perturbation()
        _warm_up()
        if self.perturbation.floor_bumps:
            params = dataclasses.replace(
                params or SceneParameters(),
                floor_bumps=self.perturbation.floor_bumps,
                bumps_seed=int(self.perturbation.seed),
            )
        self.model = build_scene(description, params, visual_meshes)
        sole_geoms = [f"{SOLE_SITE[s]}_geom" for s in Side]
        apply_to_model(self.model, self.perturbation, description.base_frame, sole_geoms)
        self.data = mujoco.MjData(self.model)
        mujoco.mj_setConst(self.model, self.data)  # masses and inertias changed: derived constants
        self._rng = np.random.default_rng(int(self.perturbation.seed))
        self._delayed: collections.deque[Observation] = collections.deque(
            maxlen=int(self.perturbation.sensor_delay) + 1
        )
        self.dt = float(self.model.opt.timestep)
        names = joint_names or description.joint_names
        self.joint_names = tuple(names)
        self._qpos, self._qvel, self._act = joint_addresses(self.model, self.joint_names)
        gains = np.array([description.servo_gains(n) for n in self.joint_names])
        self._lead = gains[:, 1] / gains[:, 0]
        self._compliance = 1.0 / gains[:, 0]  # [rad/(N m)]: a torque as a target offset
        self._limits = np.array([description.torque_limits[n] for n in self.joint_names])
        # at the limit: within a part in 1e9 of it (MuJoCo clamps to the limit exactly)
        self._at_limit = self._limits * (1.0 - 1e-9)
        self._periods_at_limit = np.zeros(len(self.joint_names), dtype=np.int64)
        self._peak_torque = np.zeros(len(self.joint_names))
        self._gyro = int(self.model.sensor("gyro").adr[0])
        self._accel = int(self.model.sensor("accel").adr[0])
        self._base = self.model.body(description.base_frame).id
        self._push = self.model.site(PUSH_SITE).id
        self._sole_bodies = {self.model.geom(f"{SOLE_SITE[s]}_geom").bodyid[0] for s in Side}
        # index arrays for one vectorised read per step, sides in Side order (left, right)
        self._sole_sites = np.array([self.model.site(SOLE_SITE[s]).id for s in Side], dtype=np.intp)
        self._wrench_rows = np.array(
            [
                [
                    self.model.sensor(f"{SOLE_SITE[s]}_{kind}").adr[0] + i
                    for kind in ("force", "torque")
                    for i in range(3)
                ]
                for s in Side
            ],
            dtype=np.intp,
        )
        # one gather each from qpos (base pose, then the joints), sensordata (both sole
        # wrenches, gyro, accelerometer), site_xmat and site_xpos (the soles) per observation
        self._pose_rows = np.concatenate([np.arange(7), self._qpos])
        self._sensor_rows = np.concatenate(
            [self._wrench_rows.ravel(), self._gyro + np.arange(3), self._accel + np.arange(3)]
        )
        self._sole_xmat_rows = (9 * self._sole_sites[:, None] + np.arange(9)).ravel()
        self._sole_xpos_rows = (3 * self._sole_sites[:, None] + np.arange(3)).ravel()
        # the layout _gather writes without bounds checks (numba): one row per joint and sensor
        assert self._qvel.shape == self._qpos.shape and self._sensor_rows.shape == (18,)
        assert self._sole_xmat_rows.shape == (18,) and self._sole_xpos_rows.shape == (6,)
        # what non_sole_floor_contact watches: not the world, a sole, a body hung from the
        # world (the free-flying pelvis) or a foot (the bodies the two ankle joints move, and
        # what hangs from them)
        ankles = [name for side in Side for name in description.leg_joints[side][4:]]
        feet = {int(self.model.joint(name).bodyid[0]) for name in ankles}
        for body in range(1, self.model.nbody):  # parents come before their children
            if int(self.model.body_parentid[body]) in feet:
                feet.add(body)
        self._watched_bodies = np.array(
            [
                body
                for body in range(1, self.model.nbody)
                if self.model.body_parentid[body] != 0 and body not in feet
            ],
            dtype=int,
        )
        # the arrays of the data read and written every step, kept: MuJoCo's fields are views
        # of buffers that live as long as the data, and each attribute access makes a new view
        d = self.data
        self._ctrl, self._xfrc_applied, self._actuator_force = d.ctrl, d.xfrc_applied, d.actuator_force
        self._qpos_all, self._qvel_all, self._sensordata = d.qpos, d.qvel, d.sensordata
        self._site_xpos, self._xipos = d.site_xpos, d.xipos
        self._site_xpos_flat, self._site_xmat_flat = d.site_xpos.reshape(-1), d.site_xmat.reshape(-1)

    def bare_step_us(self, steps: int = 500, repetitions: int = 3) -> float:
        """Wall time of one bare ``mj_step`` of this scene from its current state [us], best of
        ``repetitions`` runs of ``steps`` steps on a copy of the data (the run is not disturbed):
        the floor of a simulated millisecond."""
        import time

        best = float("inf")
        for _ in range(repetitions):
            data = copy.copy(self.data)
            start = time.perf_counter()
            for _ in range(steps):
                mujoco.mj_step(self.model, data)
            best = min(best, (time.perf_counter() - start) / steps)
        return 1e6 * best

    def reset(self, base_position: Array, base_quaternion_wxyz: Array, joint_positions: Array) -> Observation:
        """Place the robot, at rest, and settle the sensors (their noise starts again from the
        perturbation's seed: a run after a reset is the run of a new backend)."""
        mujoco.mj_resetData(self.model, self.data)
        self._delayed.clear()
        self._rng = np.random.default_rng(int(self.perturbation.seed))
        self.data.qpos[:3] = base_position
        self.data.qpos[3:7] = base_quaternion_wxyz
        self.data.qpos[self._qpos] = joint_positions
        self.data.ctrl[self._act] = joint_positions
        self._periods_at_limit[:] = 0
        self._peak_torque[:] = 0.0
        mujoco.mj_forward(self.model, self.data)
        return self.observe()

    def step(self, command: JointCommand, push_force: Array | None = None) -> Observation:
        """One period with the joint targets, and an optional push on the torso [N], world frame."""
        torques = _NO_TORQUES if command.torques is None else command.torques
        positions, velocities = command.positions, command.velocities
        n = self._act.shape[0]
        if positions.shape != (n,) or velocities.shape != (n,) or torques.shape not in ((0,), (n,)):
            shapes = f"{positions.shape}, {velocities.shape}, {torques.shape}"
            raise InputError("command", f"must have {n} joints (positions, velocities, torques): {shapes}")
        if not _targets(self._ctrl, self._act, positions, velocities, torques, self._lead, self._compliance):
            raise InputError("command", "non-finite joint positions, velocities or torques refused")
        xfrc = self._xfrc_applied
        xfrc[self._base] = 0.0
        if push_force is not None and (push_force[0] or push_force[1] or push_force[2]):
            lever = self._site_xpos[self._push] - self._xipos[self._base]
            xfrc[self._base, :3] = push_force
            xfrc[self._base, 3:] = np.cross(lever, push_force)
        mujoco.mj_step(self.model, self.data)
        at_limit, peak = self._periods_at_limit, self._peak_torque
        _count_torques(self._actuator_force, self._act, self._at_limit, at_limit, peak)
        return self.observe()

    def torque_limit_report(self) -> dict[str, object]:
        """The torque limits over the run so far: ``seconds_at_limit`` per joint that reached
        its limit [s], ``peak_fraction`` of the limit the most loaded joint reached (1: at the
        limit), and the ``peak_nm`` torque and ``limit_nm`` of every leg joint [N m]."""
        joints, dt = self.joint_names, self.dt
        peak = self._peak_torque / self._limits
        legs = {name for side in Side for name in self.description.leg_joints[side]}
        return {
            "seconds_at_limit": {
                joints[i]: round(float(n) * dt, 6) for i, n in enumerate(self._periods_at_limit) if n
            },
            "peak_fraction": float(peak.max()) if peak.size else 0.0,
            "peak_nm": {n: float(self._peak_torque[i]) for i, n in enumerate(joints) if n in legs},
            "limit_nm": {n: float(self._limits[i]) for i, n in enumerate(joints) if n in legs},
        }

    def warning_counts(self) -> dict[str, int]:
        """MuJoCo's warnings so far, by kind (empty when there were none)."""
        return {mujoco.mjtWarning(i).name: int(w.number) for i, w in enumerate(self.data.warning) if w.number}

    def observe(self) -> Observation:
        """Measurements of the current state (sensors from the last computation), with the
        perturbation's noise and delay."""
        obs = self._measure()
        p = self.perturbation
        if p.noisy:
            rng = self._rng
            obs = obs._replace(
                sole_force_local=obs.sole_force_local + rng.normal(0.0, p.ft_noise, (2, 3)),
                sole_torque_local=obs.sole_torque_local + rng.normal(0.0, p.torque_noise, (2, 3)),
                gyro=obs.gyro + rng.normal(0.0, p.gyro_noise, 3),
            )
        if p.sensor_delay:  # the sensors late; the time and the simulator's truth as they are
            self._delayed.append(obs)
            late = self._delayed[0]
            return obs._replace(
                joint_positions=late.joint_positions,
                joint_velocities=late.joint_velocities,
                gyro=late.gyro,
                accelerometer=late.accelerometer,
                sole_force_local=late.sole_force_local,
                sole_torque_local=late.sole_torque_local,
            )
        return obs

    def _measure(self) -> Observation:
        """The sensors as they are (the sole sensors report what the ankle exerts on the sole,
        in the site frame: minus the ground reaction)."""
        n = self._qvel.shape[0]
        values = np.empty(7 + 2 * n + 36)
        _gather(
            self._qpos_all,
            self._qvel_all,
            self._sensordata,
            self._site_xmat_flat,
            self._site_xpos_flat,
            self._pose_rows,
            self._qvel,
            self._sensor_rows,
            self._sole_xmat_rows,
            self._sole_xpos_rows,
            values,
        )
        return _observation(float(self.data.time), values, n)

    def non_sole_floor_contact(self) -> bool:
        """True if a body other than a sole is within 2 cm of the floor (the bodies have
        no collision geometry but the soles, so closeness stands for touching)."""
        return bool((self.data.xpos[self._watched_bodies, 2] < 0.02).any())

    def close(self) -> None:
        """Nothing to release for the simulator."""
