"""The short-cycle pattern generator: one call of :meth:`PatternGenerator.cycle` is
one 20 ms regeneration (paper Sec. 4.1, Fig. 3).

Built once (gain table, preview response matrices, robot), then updated
cheaply every cycle. Each cycle:

(a) takes the commands submitted since the last cycle;
(b) designs the timeline and the references over s + tp1 + tp2;
(c)(d) takes the CoM start state at the connection time t0 (the previous
    pattern's state, or the robot's posture at rest when motion starts);
(e) runs preview control for s + tp2 = 0.72 s;
(f)-(i) checks the generated motion with the multibody model and corrects
    the torso (:mod:`shortcycle.generation.whole_body_stage`);
and returns the next 20 ms as an immutable :class:`Segment`.

Without a whole-body model (``whole_body=False``) steps (c)(d) take the
previous cart-table state and (f)-(i) are skipped: the pattern of the
cart-table model alone.
"""

from __future__ import annotations

import copy
import logging
import math
import time
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from shortcycle.exceptions import CommandError, ShortcycleError
from shortcycle.footsteps.commands import (
    Command,
    FootstepCommand,
    PostureCommand,
    StopCommand,
    VelocityCommand,
    validate_command,
)
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.footsteps.landing_region import clamp_landing
from shortcycle.footsteps.step import Step, limit_design
from shortcycle.generation.segment import CoMState, Segment
from shortcycle.generation.upper_layer import UpperLayer
from shortcycle.generation.whole_body_stage import (
    COM_DIFFERENCE_STEP,
    BodyReferences,
    TorsoState,
    WholeBodyResult,
    WholeBodyStage,
)
from shortcycle.parameters import Parameters
from shortcycle.preview.controller import PreviewController, PreviewResult
from shortcycle.preview.model import cart_table_matrices
from shortcycle.preview.table import GainTable, load_gain_table
from shortcycle.references.feet import FeetReference, feet_reference, phase_labels
from shortcycle.references.posture import FIRST_JOINT, TORSO_PITCH, TORSO_ROLL, PostureReference
from shortcycle.references.timeline import Item, design_timeline
from shortcycle.references.zmp import zmp_reference
from shortcycle.robot.description import JVRC1, RobotDescription
from shortcycle.robot.model import RobotModel
from shortcycle.robot.whole_body import WholeBody
from shortcycle.swing.limits import SwingLimits

Array = NDArray[np.float64]
log = logging.getLogger("shortcycle")


@dataclass(frozen=True)
class GeneratorEvent:
    """Something the generator reports: a refused command, a clamped step, ...

    Attributes:
        t: Time of the cycle [s].
        kind: "refused", "clamped", "late-landing-change".
        message: What happened, in words.
    """

    t: float
    kind: str
    message: str


@dataclass(frozen=True)
class CycleReferences:
    """References designed in step (b) of one cycle.

    Attributes:
        t: Sample times of the generated interval s + tp2 [s], shape (K + 1,).
        items: The timeline.
        zmp_ref: ZMP reference over s + tp1 + tp2 [m], shape (K + N, 2).
    """

    t: Array
    items: tuple[Item, ...]
    zmp_ref: Array


SECTIONS = ("a", "b", "cd", "e", "f", "g", "h", "i")
#: Foot placement adjustments tried within one cycle before the segment is kept.
MAX_ADJUSTMENTS = 3


@dataclass(frozen=True)
class _Saved:
    """The generator's state at the start of a cycle (see ``PatternGenerator._save``)."""

    committed: tuple[Item, ...]
    feet: dict[Side, Pose2D]
    com_state: CoMState
    com_height: float
    upper: UpperLayer
    posture: PostureReference
    incoming: list[Command]
    n_events: int
    t: float
    cycles: int
    commanded: dict[int, Pose2D]
    notes: dict[int, str]
    stage: tuple[TorsoState, Array, Array, Array | None, tuple[Array, Array] | None, tuple[Array, ...]] | None


class Stopwatch:
    """Wall time of the sections of one cycle [ms]."""

    def __init__(self) -> None:
        self.laps: dict[str, float] = {}
        self._last = time.perf_counter()

    def __call__(self, name: str) -> None:
        now = time.perf_counter()
        self.laps[name] = 1e3 * (now - self._last)
        self._last = now


class PatternGenerator:
    """Regenerates the walking pattern every cycle from the current commands.

    Args:
        params: Generator parameters.
        robot: Robot description (names, geometry).
        table: Preview gain table; loaded from the cache (built if missing) by default.
        feet: Initial sole poses, world frame; default side by side around the origin.
        whole_body: Check and correct the pattern with the multibody model (Fig. 3 c-i).
        correction: Apply the correction (g)-(h); when False the multibody ZMP of
            the uncorrected pattern is still computed and reported.
    """

    def __init__(
        self,
        params: Parameters | None = None,
        robot: RobotDescription = JVRC1,
        table: GainTable | None = None,
        feet: dict[Side, Pose2D] | None = None,
        whole_body: bool = True,
        correction: bool = True,
    ) -> None:
        self.params = params or Parameters()
        self.robot = robot
        p, g = self.params.preview, self.params.gait
        self.table = table or load_gain_table(p)
        self.n_segment = round(g.cycle / p.dt)
        self.n_generate = self.n_segment + p.n_correction
        self.main = PreviewController(self.table, self.n_generate, p.n_main)
        self.upper = UpperLayer(g)
        half = 0.5 * g.foot_spacing
        self.feet: dict[Side, Pose2D] = dict(
            feet or {Side.LEFT: Pose2D(0.0, half), Side.RIGHT: Pose2D(0.0, -half)}
        )
        self.committed: tuple[Item, ...] = ()
        self.t = 0.0
        self.cycles = 0
        mid = self.feet[Side.LEFT].midpoint(self.feet[Side.RIGHT])
        self.com_state = CoMState.at_rest(mid.x, mid.y)
        self.com_height = g.com_height
        self._upper_limits = robot.upper_body_limits
        self._upper_index = {name: i for i, name in enumerate(robot.upper_body_joints)}
        self.posture = PostureReference.hold(np.concatenate([[0.0, 0.0], robot.nominal_upper_body()]))
        self.timings: dict[str, float] = {}
        lp = self.params.landing
        self._limits = SwingLimits.of(lp.max_velocity, lp.max_acceleration)
        self._retreat = np.array(lp.retreat_step)
        self._offsets: dict[int, Array] = {}
        self._commanded: dict[int, Pose2D] = {}
        self._notes: dict[int, str] = {}
        self._reported: set[tuple[int, str]] = set()
        self._ahead_error = np.zeros((0, 2))
        #: Measured CoM deviation from the plan predicted at the next connection,
        #: [position m; velocity m/s; acceleration m/s²] x (x, y), world frame, or None.
        #: Set by the closed loop before each cycle; see :meth:`_placement_adjustment`.
        self.measured_com_deviation: Array | None = None
        self.stage: WholeBodyStage | None = None
        if whole_body:
            self.robot_model = RobotModel(robot)
            body = WholeBody(self.robot_model)
            self.stage = WholeBodyStage(body, self.table, p.dt, self.n_segment, p.n_correction, correction)
            com = self.stage.initialise(self._body_references(0.0, np.zeros(1))[0], np.array([mid.x, mid.y]))
            self.com_state = CoMState.at_rest(float(com[0]), float(com[1]))
            self.com_height = float(com[2])
        self._incoming: list[Command] = []
        self.events: list[GeneratorEvent] = []
        self.last_references: CycleReferences | None = None
        self._t_samples: Array = np.asarray(p.dt * np.arange(self.main.n_reference), dtype=np.float64)

    def fork(self) -> PatternGenerator:
        """An independent copy for what-if planning; shares the immutable parts
        (gain table, robot description, preview response matrices)."""
        shared: tuple[object, ...] = (self.table, self.robot, self._upper_limits, self.main, self.params)
        if self.stage is not None:
            shared += (self.robot_model, self.stage.body, self.stage.correction)
        return copy.deepcopy(self, memo={id(x): x for x in shared})

    def continuation(self) -> Segment:
        """The next cycle from the previous cycle's plan, for when a generation fails or is
        late: its torso over the 0.72 s ahead, the feet and upper body as designed then, the
        legs by IK; the multibody ZMP is not recomputed (the reference stands in for it).
        Advances the generator by one cycle like :meth:`cycle`."""
        stage = self.stage
        if stage is None or stage._plan is None or self.last_references is None:
            raise ShortcycleError("no previous plan to continue")
        p, g = self.params.preview, self.params.gait
        n = self.n_segment
        t0 = self.t
        references = self.last_references
        shift = round((t0 - references.t[0]) / p.dt)
        torso_plan = stage._plan[0]
        rows = np.clip(np.arange(shift, shift + n + 1), 0, torso_plan.shape[0] - 1)
        t: Array = np.asarray(t0 + p.dt * np.arange(n + 1), dtype=np.float64)
        body_refs, feet_refs = self._body_references(t0, t, references.items)
        torso = torso_plan[rows]
        base = np.column_stack([torso, np.full(n + 1, body_refs.pelvis_height)])
        q = stage.body.configurations(
            base, body_refs.rpy[: n + 1], body_refs.feet[: n + 1], body_refs.upper[: n + 1]
        ).q
        zmp = zmp_reference(references.items, t)
        segment = Segment(
            t=t[:n].copy(),
            com=np.array([stage.body.com(qk) for qk in q[:n]]),
            com_velocity=np.zeros((n, 3)),
            com_acceleration=np.zeros((n, 3)),
            zmp_ref=zmp[:n].copy(),
            zmp_cart=zmp[:n].copy(),
            feet=feet_refs.pose[:n].copy(),
            feet_velocity=feet_refs.velocity[:n].copy(),
            phase=tuple(phase_labels(references.items, t[:n])),
            torso_rpy=body_refs.rpy[:n].copy(),
            upper_joints=body_refs.upper[:n].copy(),
            jerk=np.zeros((n, 2)),
            base_pose=np.column_stack([q[:n, :3], q[:n, 6], q[:n, 3:6]]),
            joints=q[:n, 7:].copy(),
            zmp_gen=zmp[:n].copy(),
            zmp_main=zmp[:n].copy(),
            correction=np.zeros((n, 2)),
        )
        velocity = (torso[n] - torso[n - 1]) / p.dt
        stage.torso = TorsoState(torso[n].copy(), velocity, np.zeros(2))
        stage.q_previous = q[n - 1].copy()
        self._retire(t0 + g.cycle)
        self.t = round((t0 + g.cycle) / p.dt) * p.dt
        self.cycles += 1
        self._report("continued", "generation failed or was late: the previous plan goes on")
        return segment

    def apply_torso_correction(self, delta_xy: Array, velocity_xy: Array | None = None) -> None:
        """Shift the start of the next cycle by the sensor-feedback torso correction
        predicted at the connection time [m] (eq. 15; method 1: position only, method 2:
        also its velocity [m/s]).

        The next cycle then starts from the state the feedback produced (Sec. 5).
        """
        if self.stage is None:
            raise ShortcycleError("torso feedback needs the whole-body model")
        delta = np.asarray(delta_xy, dtype=float)
        velocity = np.zeros(2) if velocity_xy is None else np.asarray(velocity_xy, dtype=float)
        if not (np.all(np.isfinite(delta)) and np.all(np.isfinite(velocity))):
            raise ValueError("non-finite torso correction")
        self.stage.shift_torso(delta, velocity)

    # -- commands ---------------------------------------------------------------------------

    def submit(self, command: object) -> None:
        """Queue a command for the next cycle after validating it.

        Raises:
            CommandError: The command is malformed; it is refused, reported
                in :attr:`events`, and the last good command stays in force.
        """
        try:
            validate_command(command, self._upper_limits)
        except CommandError as exc:
            self._report("refused", str(exc))
            raise
        assert isinstance(command, FootstepCommand | VelocityCommand | StopCommand | PostureCommand)
        self._incoming.append(command)

    def _report(self, kind: str, message: str) -> None:
        self.events.append(GeneratorEvent(self.t, kind, message))
        log.warning("t = %.2f s: %s: %s", self.t, kind, message)

    # -- the cycle ------------------------------------------------------------------------------

    def cycle(self) -> Segment:
        """Generate the next cycle's segment and advance by one cycle.

        With foot placement adjustment on (paper Sec. 7), a generated multibody
        ZMP that leaves the tolerance circle at the next sample shifts a landing
        (eqs. 16-20) and the cycle is generated again from the same start.
        """
        saved = self._save()
        try:
            segment = self._generate()
        except Exception:
            self._restore(saved)  # a failed generation changes nothing
            raise
        if self.stage is None or not self.params.landing.adjust:
            return segment
        for _ in range(MAX_ADJUSTMENTS):
            shift = self._placement_adjustment(segment)
            if shift is None:
                break
            key, delta, size = shift
            fresh = self.stage.model_error_now
            self._restore(saved)
            if fresh is not None:
                # generate again with the model error of this cycle's motion: the one kept
                # from the last cycle belongs to the swing before the change
                self.stage.model_error = fresh
            self._offsets[key] = self._offsets.get(key, np.zeros(2)) + delta
            self._report(
                "adjusted",
                f"ZMP error {1e3 * size:.1f} mm: landing moved by "
                f"({1e3 * delta[0]:.1f}, {1e3 * delta[1]:.1f}) mm",
            )
            segment = self._generate()
        return segment

    def _generate(self) -> Segment:
        p, g = self.params.preview, self.params.gait
        t0 = self.t
        lap = Stopwatch()
        # (a) commands
        self._retire(t0)
        self._take_commands(t0)
        lap("a")
        # (b) references
        references = self._design(t0)
        body_refs, feet_refs = None, None
        if self.stage is not None:
            body_refs, feet_refs = self._body_references(t0, references.t, references.items)
        lap("b")
        # (c)(d) start state from the whole body at the connection time
        if self.stage is not None and body_refs is not None:
            start, self.com_height = self.stage.start_state(body_refs)
            self.com_state = CoMState(q=start.q, u_prev=self.com_state.u_prev)
        lap("cd")
        # (e) preview control for s + tp2
        pref_main = references.zmp_ref
        if self.stage is not None and self.stage.model_error is not None:
            pref_main = pref_main.copy()
            d = self.stage.model_error
            pref_main[: d.shape[0]] -= d
        main = self.main.run(self.com_height, self.com_state.q, self.com_state.u_prev, pref_main)
        lap("e")
        # (f)-(i) whole-body check and correction
        whole = None
        if self.stage is not None and body_refs is not None:
            whole = self.stage.run(body_refs, references.zmp_ref, main, self.com_height, lap)
            n = self.n_segment
            self._ahead_error = whole.zmp_ahead - references.zmp_ref[n : n + whole.zmp_ahead.shape[0]]
            if whole.clamped:
                self._report("unreachable", "a leg pose was out of reach or at a joint limit; clamped")
        self.last_references = references
        segment = self._segment(t0, references, main, whole, feet_refs)
        n = self.n_segment
        self.com_state = CoMState(q=main.q[n].copy(), u_prev=main.u[n - 1].copy())
        self._commit(references.items, t0 + g.cycle - 0.5 * p.dt)
        self.t = round((t0 + g.cycle) / p.dt) * p.dt
        self.cycles += 1
        self.timings = lap.laps
        return segment

    def _retire(self, t0: float) -> None:
        """Drop the items that ended before ``t0``; landed feet take their targets."""
        eps = 1e-9
        keep = []
        for item in self.committed:
            if item.t_end <= t0 + eps:
                if isinstance(item, Step):
                    self.feet[item.swing_side] = item.target
            else:
                keep.append(item)
        self.committed = tuple(keep)

    # -- landings: region, limits, adjustment ------------------------------------------------

    def _key(self, t_begin: float) -> int:
        return round(t_begin / self.params.preview.dt)

    def _prepare_footstep(self, footstep: Footstep, t_begin: float, feet: dict[Side, Pose2D]) -> Footstep:
        """A footstep of a future step: commanded landing plus adjustment, clamped to the region."""
        key = self._key(t_begin)
        self._commanded[key] = footstep.pose
        pose = _shifted(footstep.pose, self._offsets.get(key))
        clamp = clamp_landing(
            pose, feet[footstep.side.other], footstep.side, self.params.landing, self.params.gait.foot_spacing
        )
        if clamp.clamped:
            self._notes[key] = clamp.message
            self._hold_offset(key, footstep.pose, clamp.pose)
        return replace(footstep, pose=clamp.pose)

    def _limit_design(self, step: Step) -> Step:
        """A step designed before its swing, within the free-leg limits."""
        limited, moved = limit_design(step, self._limits, self._retreat)
        if moved:
            key = self._key(step.t_begin)
            note = (
                f"{step.swing_side.value} landing drawn back to ({limited.target.x:.3f}, "
                f"{limited.target.y:.3f}) by the free-leg limits"
            )
            self._notes[key] = f"{self._notes[key]}; {note}" if key in self._notes else note
        return limited

    def _retarget(self, step: Step, requested: Pose2D | None, t0: float) -> Step:
        """The step in progress aimed at its commanded landing (new if ``requested``) plus its
        adjustment, clamped to the landing region and limited by the free-leg limits."""
        key = self._key(step.t_begin)
        if requested is not None:
            self._commanded[key] = requested
        commanded = self._commanded.get(key, step.target)
        pose = _shifted(commanded, self._offsets.get(key))
        if requested is None and key not in self._offsets:
            return step
        lp = self.params.landing
        clamp = clamp_landing(pose, step.support, step.swing_side, lp, self.params.gait.foot_spacing)
        if clamp.clamped:
            self._report_once(key, "clamped", clamp.message)
            self._hold_offset(key, commanded, clamp.pose)
        new, limited = step.with_target(clamp.pose, t0, self._limits, self._retreat)
        if limited:
            self._report_once(
                key,
                "limited",
                f"{step.swing_side.value} landing held back by the free-leg limits at "
                f"({new.target.x:.3f}, {new.target.y:.3f}, {new.target.yaw:.3f})",
            )
        return new

    def _hold_offset(self, key: int, commanded: Pose2D, clamped: Pose2D) -> None:
        """Keep only the part of a step's adjustment that the landing region lets it take
        (anti-windup: an offset beyond the region would have to unwind before it acts)."""
        if key in self._offsets:
            self._offsets[key] = np.array([clamped.x - commanded.x, clamped.y - commanded.y])

    def _report_once(self, key: int, kind: str, message: str) -> None:
        """Report the first event of a kind for a step (a clamp held over many cycles is one event)."""
        if (key, kind) not in self._reported:
            self._reported.add((key, kind))
            self._report(kind, message)

    def _placement_adjustment(self, segment: Segment) -> tuple[int, Array, float] | None:
        """Landing shift of eqs. (16)-(20) if the ZMP error of the segment exceeds ptor.

        The paper checks the next sample; here the emitted samples and the next
        few of the generated motion are checked (a sudden change of the swing
        shows in the multibody ZMP one or two samples later), and the largest
        error is used.

        Beyond the paper, when the closed loop sets :attr:`measured_com_deviation`
        (the CoM displacement and velocity of the robot tipping about a sole edge,
        measured by the IMU), the ZMP change that preview control would make for
        that start-state change (:meth:`PreviewController.state_response`) is
        added to the error: the generator starts from the planned state, but the
        landing is chosen for the state the robot is really in. A hard push tips
        a stiff robot about its heel within 40 ms; the torso correction of
        eq. (13) alone tells the generator too late (see the README).

        The target ZMP can next change at the landing of the step in progress
        (until ``te``) or, later in the single support, at the one after it:
        ``l`` is the sample of that touch-down, where the reference starts to
        move towards the new foot.

        Returns:
            The key of the step to move, the shift (x, y) [m] and the error [m], or None.
        """
        if segment.zmp_gen is None:
            return None
        p = self.params
        errors = np.vstack([segment.zmp_gen - segment.zmp_ref, self._ahead_error])  # eq. (19)
        deviation = self.measured_com_deviation
        if deviation is not None and np.all(np.isfinite(deviation)):
            # the ZMP the generation would need had it started from the measured state
            errors = errors + self.main.state_response(self.com_height, deviation, errors.shape[0])
        error = errors[int(np.argmax(np.linalg.norm(errors, axis=1)))]
        size = float(np.linalg.norm(error))
        if not size > p.landing.zmp_tolerance:
            return None
        delta_p = -(error - p.landing.zmp_tolerance * error / size)  # eq. (20)
        steps = [i for i in self.committed if isinstance(i, Step)]
        if not steps:
            return None
        t0 = segment.t[0]
        step = steps[-1]
        if t0 + p.gait.cycle >= step.te:  # this landing is fixed: move the next one
            t_begin, t_change = step.t_end, step.t_end + (step.t_land - step.t_begin)
        else:
            t_begin, t_change = step.t_begin, step.t_land
        gains = self.main.gains(self.com_height)
        l = min(max(round((t_change - t0) / p.preview.dt), 1), gains.n_preview)
        _, B, C = cart_table_matrices(p.preview.dt, gains.zh, p.preview.gravity)
        CB = float((C @ B)[0, 0])
        delta_ref = -delta_p / (CB * gains.Gp[l - 1])  # eqs. (16)-(18), with the sign of eq. (8)
        return self._key(t_begin), delta_ref, size

    def _save(self) -> _Saved:
        """What one cycle changes, to generate it again from the same start."""
        stage = self.stage
        return _Saved(
            committed=self.committed,
            feet=dict(self.feet),
            com_state=self.com_state,
            com_height=self.com_height,
            upper=self.upper.copy(),
            posture=self.posture,
            incoming=list(self._incoming),
            n_events=len(self.events),
            t=self.t,
            cycles=self.cycles,
            commanded=dict(self._commanded),
            notes=dict(self._notes),
            stage=None
            if stage is None
            else (
                stage.torso,
                stage.q_previous,
                stage.ratio,
                stage.model_error,
                stage._plan,
                stage._previous_refs,
            ),
        )

    def _restore(self, saved: _Saved) -> None:
        self.committed, self.com_state, self.com_height = saved.committed, saved.com_state, saved.com_height
        self.feet = dict(saved.feet)
        self.upper = saved.upper.copy()
        self.posture = saved.posture
        self._incoming = list(saved.incoming)
        del self.events[saved.n_events :]
        self.t, self.cycles = saved.t, saved.cycles
        self._commanded, self._notes = dict(saved.commanded), dict(saved.notes)
        if self.stage is not None and saved.stage is not None:
            (
                self.stage.torso,
                self.stage.q_previous,
                self.stage.ratio,
                self.stage.model_error,
                self.stage._plan,
                self.stage._previous_refs,
            ) = saved.stage

    def _take_commands(self, t0: float) -> None:
        for command in self._incoming:
            if isinstance(command, PostureCommand):
                targets: dict[int, float] = {}
                if command.torso_roll is not None:
                    targets[TORSO_ROLL] = float(command.torso_roll)
                if command.torso_pitch is not None:
                    targets[TORSO_PITCH] = float(command.torso_pitch)
                for name, value in command.joints.items():
                    targets[FIRST_JOINT + self._upper_index[name]] = float(value)
                self.posture = self.posture.retarget(t0, targets, self.params.gait.posture_transition)
            else:
                self.upper.accept(command)
        self._incoming.clear()
        if self.committed and isinstance(self.committed[-1], Step):
            step = self.committed[-1]
            requested, late = self.upper.requested_landing(step, t0)
            if late:
                self._report("late-landing-change", late)
            self.committed = (*self.committed[:-1], self._retarget(step, requested, t0))
        self.upper.fresh = False

    def _design(self, t0: float) -> CycleReferences:
        p, g = self.params.preview, self.params.gait
        t_ref = t0 + self._t_samples
        items = design_timeline(
            t_now=t0,
            t_until=t_ref[-1] + p.dt,
            committed=self.committed,
            feet=self.feet,
            source=self.upper.next_footstep,
            start_duration=g.start_duration,
            stop_duration=g.stop_duration,
            xy_start=g.swing_xy_start,
            xy_end=g.swing_xy_end,
            prepare=self._prepare_footstep,
            finish=self._limit_design,
        )
        return CycleReferences(
            t=t_ref[: self.n_generate + 1], items=items, zmp_ref=zmp_reference(items, t_ref)
        )

    def _body_references(
        self, t0: float, t: Array, items: tuple[Item, ...] = ()
    ) -> tuple[BodyReferences, FeetReference]:
        """Feet, pelvis orientation and upper body at the sample times ``t``, at t0 +- Δt and at
        tn +- Δt, tn = t0 + s the next connection time (see :class:`BodyReferences`); and the
        feet with their velocities, whose first rows the segment reuses."""
        h, tn = COM_DIFFERENCE_STEP, t0 + self.params.gait.cycle
        times = np.concatenate([t, [t0 + h, t0 - h, tn + h, tn - h]])
        feet = feet_reference(items, self.feet, times, self.params.gait.step_height)
        rpy, upper = self._posture(times, feet.pose)
        return BodyReferences(feet.pose, rpy, upper, self.robot.pelvis_height), feet

    def _posture(self, t: Array, feet: Array) -> tuple[Array, Array]:
        """Pelvis roll, pitch, yaw [rad] (yaw halfway between the feet) and upper-body joints [rad]
        at times ``t``, for soles ``feet`` (x, y, z, yaw) at those times."""
        posture = self.posture.value(t)
        yaw = _mean_angle(feet[:, 0, 3], feet[:, 1, 3])
        return np.column_stack([posture[:, TORSO_ROLL], posture[:, TORSO_PITCH], yaw]), posture[
            :, FIRST_JOINT:
        ]

    def _commit(self, items: tuple[Item, ...], t_limit: float) -> None:
        """Items that begin inside the emitted segment are fixed from now on."""
        kept = tuple(item for item in self.committed if not _is_interruptible(item))
        new = [item for item in items[len(kept) :] if item.t_begin < t_limit]
        source_index = 0
        for item in new:
            if isinstance(item, Step):
                note = self._notes.pop(self._key(item.t_begin), None)
                if note:
                    self._report_once(self._key(item.t_begin), "clamped", note)
                if self.upper.velocity is not None and self.upper.clamped.get(source_index, False):
                    self._report(
                        "clamped",
                        f"velocity command clamped to the stride limits for the {item.swing_side.value} step",
                    )
                self.upper.consume()
                source_index += 1
        self.committed = (*kept, *new)

    def _segment(
        self,
        t0: float,
        references: CycleReferences,
        main: PreviewResult,
        whole: WholeBodyResult | None,
        feet_refs: FeetReference | None,
    ) -> Segment:
        n = self.n_segment
        t = references.t[:n]
        if feet_refs is None:
            feet = feet_reference(references.items, self.feet, t, self.params.gait.step_height)
        else:
            feet = FeetReference(feet_refs.pose[:n].copy(), feet_refs.velocity[:n].copy())
        rpy, upper = self._posture(t, feet.pose)
        com = np.column_stack([main.q[:n, 0, :], np.full(n, self.com_height)])
        extra: dict[str, Array] = {}
        if whole is not None:
            com = whole.com
            q = whole.q
            extra = {
                "base_pose": np.column_stack([q[:, :3], q[:, 6], q[:, 3:6]]),  # quaternion w first
                "joints": q[:, 7:].copy(),
                "zmp_gen": whole.zmp_gen,
                "zmp_main": whole.zmp_main,
                "correction": whole.correction,
            }
        com_velocity = np.column_stack([main.q[:n, 1, :], np.zeros(n)])
        com_acceleration = np.column_stack([main.q[:n, 2, :], np.zeros(n)])
        return Segment(
            t=t.copy(),
            com=com,
            com_velocity=com_velocity,
            com_acceleration=com_acceleration,
            zmp_ref=references.zmp_ref[:n].copy(),
            zmp_cart=main.p[:n].copy(),
            feet=feet.pose,
            feet_velocity=feet.velocity,
            phase=tuple(phase_labels(references.items, t)),
            torso_rpy=rpy,
            upper_joints=upper.copy(),
            jerk=main.u[:n].copy(),
            **extra,
        )


def _shifted(pose: Pose2D, offset: Array | None) -> Pose2D:
    """``pose`` moved by a world-frame offset (x, y) [m]."""
    if offset is None:
        return pose
    return Pose2D(pose.x + float(offset[0]), pose.y + float(offset[1]), pose.yaw)


def _is_interruptible(item: Item) -> bool:
    return not isinstance(item, Step) and not item.is_stop


def _mean_angle(a: Array, b: Array) -> Array:
    """Angle halfway between ``a`` and ``b`` along the shorter arc [rad]."""
    return a + 0.5 * (np.mod(b - a + math.pi, 2.0 * math.pi) - math.pi)
