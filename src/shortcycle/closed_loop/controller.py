"""The closed loop: the 20 ms generator, 1 ms playback and sensor feedback on a backend
(paper Fig. 1). ``shortcycle walk`` runs it on JVRC-1 in MuJoCo.

Timing (Sec. 5, :mod:`.timing`): the generation for the cycle that connects at ``tu``
starts at ``ts = tu - 20 ms``, from the generator's own state at ``tu`` plus the feedback
correction predicted with eq. (15); meanwhile the robot plays the current pattern
(:mod:`.playback`), interpolated from 10 ms to 1 ms, with the torso moved by the
correction of eq. (13) and the legs solved again for it. When the new pattern takes over,
the correction it absorbed is taken off. Failed or late generations: :mod:`.guard`.

Beyond the paper, the IMU-measured tipping of the robot at ``ts`` (its CoM displacement
and velocity, :mod:`shortcycle.feedback.tilt`) is handed to the generator for the foot
placement adjustment.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from shortcycle.closed_loop.guard import GenerationGuard
from shortcycle.closed_loop.log import SimLog
from shortcycle.closed_loop.playback import Playback, prepare_playback
from shortcycle.closed_loop.playback import warm_up as warm_up_playback
from shortcycle.closed_loop.timing import METHODS, connect, measured_deviation
from shortcycle.exceptions import GenerationError, InputError
from shortcycle.feedback import attitude, floor
from shortcycle.feedback import period as fp
from shortcycle.feedback.attitude import Attitude
from shortcycle.feedback.floor import Floor, relative_to_floor
from shortcycle.feedback.soles import SoleKinematics
from shortcycle.feedback.torso import TorsoFeedback
from shortcycle.feedback.zmp import LOADED
from shortcycle.generation.generator import PatternGenerator
from shortcycle.generation.pattern import CsvStream, Pattern
from shortcycle.generation.segment import Segment
from shortcycle.scenarios import Scenario
from shortcycle.simulation.backend import Backend, JointCommand, Observation

if TYPE_CHECKING:
    from shortcycle.closed_loop.realtime import RealtimeOptions

Array = NDArray[np.float64]

#: A push: force on the torso [N], world frame, as a function of time [s].
PushProfile = Callable[[float], Array]
#: The robot has fallen when its pelvis is below this height [m], or below
#: :data:`FALL_SHARE` of its walking pelvis height if that is lower (:func:`fall_height`).
FALL_HEIGHT = 0.5
#: The share of the robot file's walking pelvis height below which a smaller robot has
#: fallen: 0.65 keeps the 0.5 m that every figure of JVRC-1 and TALOS was measured with
#: (their pelvis at 0.82 and 0.98 m: 0.53 and 0.64 m); a 0.4 m pelvis falls below 0.26 m.
FALL_SHARE = 0.65
#: Rows of the log allocated before the run, at most (4.4 simulated minutes at 1 ms; a longer
#: run's log grows as it goes).
LOG_ROWS_AT_FIRST = 1 << 18
#: Rows of a streamed log written at a time (10 simulated seconds; 12 ms to write: real time
#: writes smaller blocks, :data:`shortcycle.closed_loop.realtime.REALTIME_LOG_BLOCK`).
LOG_BLOCK = 10_000


@dataclass
class WalkResult:
    """What a closed-loop run produced.

    Attributes:
        pattern: The pattern played, 10 ms samples.
        log: The 1 ms log.
        fell: Whether the robot fell; ``fall_time`` when [s].
        deadline_misses: Generations over their budget (the cycle, 20 ms) (not the first, made before the
            loop starts: nothing waits for it), late ones in real time.
        failures: Why each failed generation failed (it was continued from the last plan).
        stop_reason: Why the run ended early without a fall, or None.
        wall_time, sim_time: Wall and simulated time of the run [s].
        generation_ms: Wall time of each generation [ms].
        realtime: Figures of a real-time run (:meth:`WalkingController.run`), or None.
    """

    pattern: Pattern
    log: SimLog
    fell: bool
    fall_time: float | None
    deadline_misses: int
    failures: list[str]
    stop_reason: str | None
    wall_time: float
    sim_time: float
    generation_ms: list[float]
    realtime: dict[str, Any] | None = None

    @property
    def failed_generations(self) -> int:
        return len(self.failures)


class WalkingController:
    """Runs the generator against a backend with the paper's timing and feedback.

    Args:
        generator: A generator with the whole-body model.
        backend: The robot (simulated or real).
        k1: Feedback gain of eq. (13) per control period (paper: 1e-3 with method 1,
            2e-4 with method 2).
        deadline: Generation budget [s] (default: the cycle s, 20 ms).
        torque_feedforward: Add the pattern's inverse-dynamics joint torques.
        method: Prediction of eq. (15): 1 (correction velocity taken as zero, the
            paper's choice and the default) or 2 (the correction keeps the velocity
            it had over the last cycle, which enters the start state too).
        tilt_term: Give the generator the CoM deviation of the robot tipping about a
            sole edge, measured by the pelvis IMU at ``ts`` and carried to ``tu``, for
            its foot placement adjustment (beyond the paper; see
            :mod:`shortcycle.feedback.tilt`), and for the step timing adjustment, which
            acts only on a measured tipping. False: the adjustment sees only the
            generated ZMP error, as in the paper, and the step timing stays.
        follow_floor: Estimate the floor's inclination and lean the robot into it, and
            measure the tipping relative to the floor (beyond the paper, which walks on
            a level floor; :mod:`shortcycle.feedback.floor`). False: the floor is taken
            as level.
    """

    def __init__(
        self,
        generator: PatternGenerator,
        backend: Backend,
        k1: float = 1e-3,
        deadline: float | None = None,
        torque_feedforward: bool = True,
        method: int = 1,
        tilt_term: bool = True,
        follow_floor: bool = True,
    ) -> None:
        if generator.body is None or generator.last_configuration is None:
            raise InputError("generator", "the closed loop needs the whole-body generator")
        if method not in METHODS:
            raise InputError("method", f"must be 1 or 2 (eq. 15), got {method}")
        self.gen = generator
        self.backend = backend
        self.feedback = TorsoFeedback(k1)
        self.deadline = generator.params.gait.cycle if deadline is None else deadline
        self.body = generator.body
        self.torque_feedforward = torque_feedforward
        self.method = method
        self.tilt_term = tilt_term
        self.soles = SoleKinematics(generator.robot_model)
        fp.warm_up()  # the loop's kernels loaded now, not in its first periods
        warm_up_playback()
        self.follow_floor = follow_floor
        self.sole_half = generator.robot.sole_half_size
        self.fall_height = fall_height(generator.robot.pelvis_height)

    def run(
        self,
        scenario: Scenario,
        push: PushProfile | None = None,
        progress: Callable[[float], None] | None = None,
        realtime: RealtimeOptions | None = None,
        stream_to: Path | None = None,
    ) -> WalkResult:
        """Walk through ``scenario``; stops early if the robot falls or the generation
        cannot go on (the reason is in the result).

        Args:
            realtime: Run in real time (:mod:`.realtime`): the loop paced by the wall
                clock, the generation beside it, a result used only if it arrived by
                ``tu``. None (the default): lock-step, the simulation waits for each
                generation (reproducible).
            stream_to: A folder to stream ``pattern.csv`` and ``sim.csv`` into as the run
                goes; the result's pattern and log then hold only their last blocks (the
                log's figures cover the whole run). None: everything stays in memory.
        """
        if realtime is not None:
            from shortcycle.closed_loop.realtime import run_realtime

            return run_realtime(self, scenario, realtime, push, progress, stream_to)
        gen = self.gen
        run = self.start(scenario, stream_to)
        guard = GenerationGuard(gen, self.deadline, list(scenario.commands))
        current = guard.next_segment(on_deadline=False)  # before the loop: nothing waits for it
        absorbed = np.zeros(2)
        start_of_cycle = np.zeros(2)
        stop_reason = None
        try:
            for _ in range(run.cycles):
                run.pattern.append(current)
                # ts: the current pattern takes over; the next one, connecting at tu, starts
                # from the predicted correction (eq. 15)
                prediction = connect(self.feedback, absorbed, start_of_cycle, self.method, run.cycle)
                run.previous_q[:2] += absorbed  # the last sample played, in this pattern's frame
                gen.apply_torso_correction(prediction.offset, prediction.velocity)
                start_of_cycle = self.feedback.correction.copy()
                try:
                    nxt = guard.next_segment(self.deviation(run, current))
                except GenerationError as exc:
                    stop_reason = str(exc)
                    break
                playback = prepare_playback(
                    self.body,
                    gen.robot_model,
                    current,
                    nxt,
                    prediction.offset,
                    run.previous_q,
                    run.dt,
                    run.steps_per_sample,
                    run.periods,
                    self.torque_feedforward,
                )
                run.previous_q = playback.last_configuration.copy()
                if self.play(run, playback, push):
                    break
                if progress is not None:
                    progress(run.obs.t if run.obs is not None else 0.0)
                current, absorbed = nxt, prediction.offset
        except BaseException:  # an interruption too: what was logged reaches the files
            run.abandon()
            raise
        return run.result(guard, stop_reason)

    def start(self, scenario: Scenario, stream_to: Path | None = None, block: int | None = None) -> LoopRun:
        """Put the robot at the generator's first configuration and set up a run (streaming
        its pattern and log into ``stream_to`` if given, ``block`` rows of the log at a
        time, :data:`LOG_BLOCK` by default, and the pattern's segments of as long)."""
        block = LOG_BLOCK if block is None else block
        gen = self.gen
        q0 = gen.last_configuration
        assert q0 is not None
        self.backend.reset(q0[:3], np.array([q0[6], q0[3], q0[4], q0[5]]), q0[7:])
        cycle, dt, period = gen.params.gait.cycle, gen.params.preview.dt, self.backend.dt
        periods = round(cycle / period)  # control periods per cycle
        cycles = round(scenario.duration / cycle)
        names = gen.robot.joint_names
        pattern_stream = None if stream_to is None else CsvStream(stream_to / "pattern.csv")
        log_stream = None if stream_to is None else CsvStream(stream_to / "sim.csv")
        rows = min(cycles * periods, LOG_ROWS_AT_FIRST if stream_to is None else block)
        com_per_pelvis = self.body.com_per_pelvis_shift(q0)
        return LoopRun(
            pattern=Pattern(names, pattern_stream, keep=max(1, block // periods)),
            log=SimLog(capacity=rows, stream=log_stream, joint_names=names, cycle=cycle),
            cycle=cycle,
            dt=dt,
            period=period,
            steps_per_sample=round(dt / period),
            periods=periods,
            cycles=cycles,
            previous_q=q0.copy(),
            estimates=fp.estimates(Attitude.from_quaternion_wxyz(q0[[6, 3, 4, 5]]).rotation),
            com_per_pelvis=com_per_pelvis,
            settings=self.settings(period, com_per_pelvis),
        )

    def settings(self, dt: float, com_per_pelvis: Array) -> Array:
        """The feedback's settings for a cycle's periods of ``dt`` [s]
        (:mod:`shortcycle.feedback.period`): the estimates' constants, eq. (13)'s gain and
        limit, and the lean's CoM height and ``com_per_pelvis`` (:class:`LoopRun`)."""
        p = np.empty(fp.SETTINGS)
        p[fp.P_DT] = dt
        p[fp.P_LOW_PASS] = dt / attitude.TAU_A
        p[fp.P_G] = attitude.G
        p[fp.P_K_P], p[fp.P_TRUST] = attitude.K_P, attitude.TRUST
        p[fp.P_K_ALIGN], p[fp.P_TRUST_ALIGN] = attitude.K_ALIGN, attitude.TRUST_ALIGN
        p[fp.P_ALIGN_TIME] = attitude.ALIGN_TIME
        p[fp.P_FOLLOW] = 1.0 if self.follow_floor else 0.0
        p[fp.P_HALF_X], p[fp.P_HALF_Y] = self.sole_half
        p[fp.P_INNER], p[fp.P_LOADED] = floor.INNER, LOADED
        p[fp.P_FLOOR_RATE] = dt / floor.TAU
        p[fp.P_STILL], p[fp.P_COS_STEEPEST] = floor.STILL, math.cos(floor.STEEPEST)
        p[fp.P_K1], p[fp.P_LIMIT] = self.feedback.k1, self.feedback.limit
        p[fp.P_COM_HEIGHT] = self.gen.com_height
        p[fp.P_COM_PER_PELVIS_X], p[fp.P_COM_PER_PELVIS_Y] = com_per_pelvis
        return p

    def deviation(self, run: LoopRun, current: Segment) -> Array | None:
        """The measured tipping handed to the generator at ts (None without the tilt term)."""
        if not self.tilt_term or run.obs is None:
            return None
        pelvis = Attitude(relative_to_floor(run.floor, run.attitude.rotation))
        return measured_deviation(pelvis, run.obs.gyro, current.torso_rpy[0], self.gen.com_height, run.cycle)

    def play(
        self,
        run: LoopRun,
        playback: Playback,
        push: PushProfile | None,
        after_period: Callable[[float], Playback | None] | None = None,
    ) -> bool:
        """Play one cycle, period by period: command, step, measured ZMP, feedback, log;
        ``after_period`` (with the simulated time [s]) ends each period, and may hand back
        the playback for the periods still to come. True if the robot fell."""
        backend, dt, log = self.backend, run.period, run.log
        p, m, s = run.settings, run.measurements, run.estimates
        p[fp.P_COM_HEIGHT] = self.gen.com_height  # the one setting a cycle may change
        s[fp.S_CORRECTION] = self.feedback.correction
        fp.shift_of(p, s)
        feet, zmp_reference = playback.feet, playback.zmp
        left, right = m[fp.IN_LEFT], m[fp.IN_RIGHT]
        try:
            for i in range(run.periods):
                command = playback.command(i, s[fp.S_SHIFT], run.last, dt) or run.last
                assert command is not None
                run.last = command
                obs = run.obs
                if push is None:
                    force = run.no_push
                    obs = backend.step(command)
                else:  # at the end of this period
                    force = push(obs.t + dt if obs is not None else dt)
                    obs = backend.step(command, force)
                run.obs = obs
                m[fp.IN_GYRO], m[fp.IN_ACC] = obs.gyro, obs.accelerometer
                m[fp.IN_COM_ACC] = playback.com_acceleration[i]
                m[fp.IN_FEET], m[fp.IN_ZMP_REF] = feet[i].ravel(), zmp_reference[i]
                m[fp.IN_FORCE], m[fp.IN_TORQUE] = obs.sole_force_local.ravel(), obs.sole_torque_local.ravel()
                self.soles.homogeneous(obs.joint_positions, left, right)
                m[fp.IN_T] = obs.t
                fp.period_feedback(p, m, s)
                log.add(obs, s[fp.S_ZMP], s[fp.S_CORRECTION], force, zmp_reference[i])
                if obs.base_position[2] < self.fall_height or (i == 0 and _other_contact(backend)):
                    run.fall_time = obs.t
                    return True
                if after_period is not None:
                    playback = after_period(obs.t) or playback
                    feet, zmp_reference = playback.feet, playback.zmp
        finally:
            self.feedback.correction = s[fp.S_CORRECTION].copy()
        return False


def fall_height(pelvis_height: float) -> float:
    """The pelvis height [m] below which a robot walking with its pelvis at ``pelvis_height``
    [m] has fallen: :data:`FALL_HEIGHT`, or :data:`FALL_SHARE` of its pelvis height if lower."""
    return min(FALL_HEIGHT, FALL_SHARE * pelvis_height)


@dataclass
class LoopRun:
    """What one closed-loop run carries from period to period.

    Attributes:
        pattern: The pattern played so far.
        log: The 1 ms log.
        cycle, dt, period: Cycle, sampling period and control period [s].
        steps_per_sample, periods, cycles: Control periods per sample and per cycle, and
            the cycles of the run.
        previous_q: The last configuration played (pinocchio order).
        estimates: What the feedback estimates, moved on every period in place
            (:mod:`shortcycle.feedback.period`): the pelvis orientation from the IMU
            (:attr:`attitude`), the floor's inclination (:attr:`floor`), the torso
            correction, the measured ZMP.
        com_per_pelvis: How far the CoM moves per metre the torso correction moves the pelvis
            (x, y): the lean into a slope is a CoM offset.
        measurements: The current period's measurements, gathered for the feedback.
        settings: The feedback's settings (:meth:`WalkingController.settings`).
        last: The last joint command, obs: the last observation.
        fall_time: When the robot fell [s], or None.
    """

    pattern: Pattern
    log: SimLog
    cycle: float
    dt: float
    period: float
    steps_per_sample: int
    periods: int
    cycles: int
    previous_q: Array
    estimates: Array
    com_per_pelvis: Array
    settings: Array
    measurements: Array = field(default_factory=lambda: np.zeros(fp.INPUTS))
    last: JointCommand | None = None
    obs: Observation | None = None
    fall_time: float | None = None
    no_push: Array = field(default_factory=lambda: np.zeros(3))
    wall: float = field(default_factory=time.perf_counter)

    @property
    def attitude(self) -> Attitude:
        """The pelvis orientation estimated so far (:mod:`shortcycle.feedback.attitude`)."""
        s = self.estimates
        force = s[fp.S_FORCE]
        return Attitude(s[fp.S_ROTATION].reshape(3, 3).copy(), None if np.isnan(force[0]) else force.copy())

    @property
    def floor(self) -> Floor:
        """The floor's inclination estimated so far (:mod:`shortcycle.feedback.floor`)."""
        return Floor(self.estimates[fp.S_NORMAL].copy())

    def abandon(self) -> None:
        """The run ends early (an exception, Ctrl-C): its streams, if any, are written with
        what was logged so far."""
        self.pattern.finish()
        self.log.finish()

    def result(
        self, guard: GenerationGuard, stop_reason: str | None, realtime: dict[str, Any] | None = None
    ) -> WalkResult:
        """The run's outcome (the streams, if any, finished after the run's wall time is
        taken: turning them into CSV is not the loop's work)."""
        wall = time.perf_counter() - self.wall
        self.pattern.finish()
        self.log.finish()
        log = self.log
        return WalkResult(
            self.pattern,
            log,
            self.fall_time is not None,
            self.fall_time,
            guard.misses,
            guard.failures,
            stop_reason,
            wall,
            log.figures.t_last,
            guard.generation_ms,
            realtime,
        )


def _other_contact(backend: Backend) -> bool:
    """Whether a body other than a sole touches the floor (backends that can tell)."""
    check = getattr(backend, "non_sole_floor_contact", None)
    return bool(check()) if check is not None else False
