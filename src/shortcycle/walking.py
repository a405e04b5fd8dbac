"""The closed loop: the 20 ms generator, 1 ms playback and sensor feedback on a
backend (paper Fig. 1). ``shortcycle walk`` runs it on JVRC-1 in MuJoCo.

Timing (Sec. 5): the generation for the cycle that connects at ``tu`` starts
at ``ts = tu - 20 ms``, from the generator's own state at ``tu`` plus the
feedback correction predicted with eq. (15), method 1; meanwhile the robot
plays the current pattern, interpolated from 10 ms to 1 ms, with the torso
moved by the correction of eq. (13) and the legs solved again for it. When the
new pattern takes over, the correction it absorbed is taken off.

Beyond the paper, the IMU-measured tipping of the robot at ``ts`` (its CoM
displacement and velocity, :mod:`shortcycle.feedback.tilt`) is handed to the
generator for the foot placement adjustment.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from shortcycle.exceptions import CommandError
from shortcycle.feedback.tilt import predicted_deviation_state, tilt_com_deviation
from shortcycle.feedback.torso import TorsoFeedback
from shortcycle.feedback.zmp import measured_zmp
from shortcycle.footsteps.footstep import Side
from shortcycle.generation.generator import PatternGenerator
from shortcycle.generation.pattern import Pattern
from shortcycle.generation.segment import Segment
from shortcycle.robot.feedforward import contact_torques
from shortcycle.scenarios import Scenario
from shortcycle.simulation.backend import Backend, JointCommand, Observation

Array = NDArray[np.float64]

#: A push: force on the torso [N], world frame, as a function of time [s].
PushProfile = Callable[[float], Array]


@dataclass
class SimLog:
    """Rows of ``sim.csv``, one per control period."""

    t: list[float] = field(default_factory=list)
    base: list[Array] = field(default_factory=list)
    joints: list[Array] = field(default_factory=list)
    zmp: list[Array] = field(default_factory=list)
    fz: list[tuple[float, float]] = field(default_factory=list)
    correction: list[Array] = field(default_factory=list)
    push: list[Array] = field(default_factory=list)
    zmp_reference: list[Array] = field(default_factory=list)

    def add(self, obs: Observation, zmp: Array, correction: Array, push: Array, reference: Array) -> None:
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


@dataclass
class WalkResult:
    """What a closed-loop run produced."""

    pattern: Pattern
    log: SimLog
    fell: bool
    fall_time: float | None
    deadline_misses: int
    failed_generations: int
    wall_time: float
    sim_time: float
    generation_ms: list[float]


class WalkingController:
    """Runs the generator against a backend with the paper's timing and feedback.

    Args:
        generator: A generator with the whole-body model.
        backend: The robot (simulated or real).
        k1: Feedback gain of eq. (13) per control period (paper: 1e-3 with method 1,
            2e-4 with method 2).
        deadline: Generation budget [s] (the cycle, 20 ms).
        torque_feedforward: Add the pattern's inverse-dynamics joint torques.
        method: Prediction of eq. (15): 1 (correction velocity taken as zero, the
            paper's choice and the default) or 2 (the correction keeps the velocity
            it had over the last cycle, which enters the start state too).
        tilt_term: Give the generator the CoM deviation of the robot tipping about a
            sole edge, measured by the pelvis IMU at ``ts`` and carried to ``tu``, for
            its foot placement adjustment (beyond the paper; see
            :mod:`shortcycle.feedback.tilt`). False: the adjustment sees only the
            generated ZMP error, as in the paper.
    """

    def __init__(
        self,
        generator: PatternGenerator,
        backend: Backend,
        k1: float = 1e-3,
        deadline: float = 0.02,
        torque_feedforward: bool = True,
        method: int = 1,
        tilt_term: bool = True,
    ) -> None:
        if generator.stage is None:
            raise ValueError("the closed loop needs the whole-body generator")
        self.gen = generator
        self.backend = backend
        self.feedback = TorsoFeedback(k1)
        self.deadline = deadline
        self.body = generator.stage.body
        self.torque_feedforward = torque_feedforward
        if method not in (1, 2):
            raise ValueError(f"method must be 1 or 2 (eq. 15), got {method}")
        self.method = method
        self.tilt_term = tilt_term
        self._previous_q = generator.stage.q_previous.copy()

    def run(
        self,
        scenario: Scenario,
        push: PushProfile | None = None,
        progress: Callable[[float], None] | None = None,
    ) -> WalkResult:
        """Walk through ``scenario``; stops early if the robot falls."""
        gen, backend = self.gen, self.backend
        stage = gen.stage
        assert stage is not None
        q0 = stage.q_previous
        backend.reset(q0[:3], np.array([q0[6], q0[3], q0[4], q0[5]]), q0[7:])
        pattern = Pattern(gen.robot.joint_names)
        log = SimLog()
        pending = list(scenario.commands)
        steps_per_sample = round(gen.params.preview.dt / backend.dt)
        generation_ms: list[float] = []
        misses = failures = 0

        def generate() -> Segment | None:
            nonlocal misses, failures
            while pending and pending[0].t <= gen.t + 1e-9:
                try:
                    gen.submit(pending.pop(0).command)
                except CommandError:
                    pass  # refused and reported; the last good command stays
            start = time.perf_counter()
            try:
                segment = gen.cycle()
            except Exception:  # a failed generation must not stop the robot
                failures += 1
                try:
                    return gen.continuation()
                except Exception:
                    return None
            elapsed = time.perf_counter() - start
            generation_ms.append(1e3 * elapsed)
            if elapsed > self.deadline:
                misses += 1
            if not segment.is_finite():
                failures += 1
                return None
            return segment

        current = generate()
        if current is None:
            raise RuntimeError("the first generation failed")
        absorbed_current = np.zeros(2)
        start_of_cycle = np.zeros(2)
        wall = time.perf_counter()
        fell, fall_time = False, None
        last: JointCommand | None = None
        obs: Observation | None = None
        n_cycles = round(scenario.duration / gen.params.gait.cycle)
        for _ in range(n_cycles):
            pattern.append(current)
            # ts: the current pattern takes over and absorbs its share of the correction;
            # the next one, connecting at tu = ts + 20 ms, starts from the predicted correction
            rate = (self.feedback.correction - start_of_cycle) / gen.params.gait.cycle  # ΔẊh over the cycle
            self.feedback.rebase(absorbed_current)
            self._previous_q[:2] += absorbed_current  # the last sample played, in this pattern's frame
            predicted = self.feedback.predicted()
            if self.method == 2:  # eq. (15), method 2: the correction keeps its velocity
                predicted = predicted + rate * gen.params.gait.cycle
                gen.apply_torso_correction(predicted, rate)
            else:
                gen.apply_torso_correction(predicted)
            start_of_cycle = self.feedback.correction.copy()
            if self.tilt_term and obs is not None:
                displacement, velocity = tilt_com_deviation(
                    obs.base_quaternion, current.torso_rpy[0], obs.gyro, gen.com_height
                )
                gen.measured_com_deviation = predicted_deviation_state(
                    displacement, velocity, gen.params.gait.cycle
                )
            nxt = generate()
            if nxt is None:  # neither a generation nor a continuation: stop rather than guess
                break
            samples = self._samples(current, nxt, predicted)
            torques = self._feedforward(current, samples) if self.torque_feedforward else None
            joints, slopes = self._joint_samples(samples)
            for i in range(round(gen.params.gait.cycle / backend.dt)):
                s_k = i / steps_per_sample
                k = int(s_k)
                w = s_k - k
                zmp_reference = (1.0 - w) * samples["zmp"][k] + w * samples["zmp"][k + 1]
                tau = None if torques is None else (1 - w) * torques[k] + w * torques[k + 1]
                command = self._command(joints, slopes, k, w, last, tau)
                if command is None:
                    command = last
                assert command is not None
                last = command
                t_now = log.t[-1] + backend.dt if log.t else backend.dt
                force = push(t_now) if push is not None else np.zeros(3)
                obs = backend.step(command, force)
                zmp = measured_zmp(obs.sole_force, obs.sole_torque, obs.sole_position)
                correction = self.feedback.update(zmp, zmp_reference)
                log.add(obs, zmp, correction, force, zmp_reference)
                if obs.base_position[2] < 0.5 or (i == 0 and _other_contact(backend)):
                    fell, fall_time = True, obs.t
                    break
            if fell:
                break
            if progress is not None:
                progress(log.t[-1])
            current, absorbed_current = nxt, predicted
        return WalkResult(
            pattern,
            log,
            fell,
            fall_time,
            misses,
            failures,
            time.perf_counter() - wall,
            log.t[-1] if log.t else 0.0,
            generation_ms,
        )

    def _samples(self, current: Segment, nxt: Segment, offset: Array) -> dict[str, Array]:
        """The current segment's samples and the next segment's first two, expressed in the
        current pattern's frame (the next pattern absorbed ``offset`` [m] of the torso
        correction: its torso is moved back and its legs solved again)."""
        assert current.base_pose is not None and nxt.base_pose is not None
        assert current.joints is not None and current.zmp_gen is not None and nxt.zmp_gen is not None
        base_next = nxt.base_pose[:2, :3].copy()
        base_next[:, :2] -= offset
        q_next = self.body.configurations(base_next, nxt.torso_rpy[:2], nxt.feet[:2], nxt.upper_joints[:2]).q
        rows = [
            np.concatenate([b[:3], b[4:7], b[3:4], j])
            for b, j in zip(current.base_pose, current.joints, strict=True)
        ]
        return {
            "base": np.vstack([current.base_pose[:, :3], base_next[:1]]),
            "rpy": np.vstack([current.torso_rpy, nxt.torso_rpy[:1]]),
            "feet": np.concatenate([current.feet, nxt.feet[:1]]),
            "upper": np.vstack([current.upper_joints, nxt.upper_joints[:1]]),
            "zmp": np.vstack([current.zmp_gen, nxt.zmp_gen[:1]]),
            "zmp_ref": np.vstack([current.zmp_ref, nxt.zmp_ref[:1]]),
            "q": np.vstack([np.array(rows), q_next]),  # pinocchio configurations, 4 rows
        }

    def _feedforward(self, current: Segment, samples: dict[str, Array]) -> Array:
        """Joint torques at the samples of the current segment and the first of the next."""
        q = np.vstack([self._previous_q[None, :], samples["q"]])  # 5 rows: one before, four
        self._previous_q = samples["q"][1].copy()
        v, a = self.body.finite_differences(q, self.gen.params.preview.dt)
        out = []
        for i in range(3):
            weights = _contact_weights(samples["feet"][i], samples["zmp_ref"][i])
            out.append(contact_torques(self.gen.robot_model, q[i + 1], v[i], a[i], weights))
        return np.array(out)

    def _joint_samples(self, samples: dict[str, Array]) -> tuple[Array, Array]:
        """Joint angles at the three samples of this cycle and their change per metre of torso
        correction in x and y (the leg IK at the torso moved by 1 mm), shape (3, n) and (3, n, 2).

        Between samples, and for the small corrections of eq. (13), the legs follow by
        linear interpolation of these: one IK batch per cycle instead of one per ms.
        """
        e = 1e-3
        base = np.vstack([samples["base"]] * 3)
        base[3:6, 0] += e
        base[6:9, 1] += e
        tile = lambda x: np.concatenate([x] * 3)  # noqa: E731
        q = self.body.configurations(
            base, tile(samples["rpy"]), tile(samples["feet"]), tile(samples["upper"])
        ).q
        nominal = q[0:3, 7:]
        slopes = np.stack([(q[3:6, 7:] - nominal) / e, (q[6:9, 7:] - nominal) / e], axis=2)
        return nominal, slopes

    def _command(
        self,
        joints: Array,
        slopes: Array,
        k: int,
        w: float,
        last: JointCommand | None,
        torques: Array | None = None,
    ) -> JointCommand | None:
        """Joint targets for the interpolated pattern with the torso moved by the feedback."""
        nominal = (1.0 - w) * joints[k] + w * joints[k + 1]
        slope = (1.0 - w) * slopes[k] + w * slopes[k + 1]
        positions = nominal + slope @ self.feedback.correction
        if last is None:
            velocities = np.zeros_like(positions)
        else:
            velocities = (positions - last.positions) / self.backend.dt
        if not math.isfinite(float(positions.sum() + velocities.sum())):
            return None
        return JointCommand(positions, velocities, torques)


def _contact_weights(feet: Array, zmp: Array) -> dict[Side, float]:
    """Share of the floor wrench per foot at a sample (soles (2, 4), reference ZMP (2,)): a
    foot in the air carries none; in double support the shares follow where the reference
    ZMP lies between the soles."""
    down = feet[:, 2] <= 1e-6
    if down.all():
        left, right = feet[0, :2], feet[1, :2]
        axis = left - right
        s = float(np.clip(np.dot(zmp - right, axis) / max(float(np.dot(axis, axis)), 1e-9), 0.05, 0.95))
        return {Side.LEFT: s, Side.RIGHT: 1.0 - s}
    return {Side.LEFT: 1.0 if down[0] else 0.0, Side.RIGHT: 1.0 if down[1] else 0.0}


def _other_contact(backend: Backend) -> bool:
    check = getattr(backend, "non_sole_floor_contact", None)
    return bool(check()) if check is not None else False
