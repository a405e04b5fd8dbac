"""One generation cycle, paper Fig. 3: ``(state, inputs) -> (segment, new state)``.

:func:`generate` is Fig. 3 (a)-(i) from one start; :func:`cycle` adds the foot
placement adjustment of Sec. 7, generating again from the same start with a landing
moved (nothing of the start state changes, so a discarded attempt leaves no trace);
:func:`continuation` continues the last plan when a generation fails or is late. After the
adjustment, :mod:`.step_timing` may bring touch-downs forward (beyond the paper).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from shortcycle.events import EventKind, GeneratorEvent
from shortcycle.exceptions import GenerationError, InputError
from shortcycle.footsteps.footstep import Side
from shortcycle.footsteps.step import Step
from shortcycle.generation.adjustment import LandingShift, placement_adjustment, worst_error
from shortcycle.generation.design import (
    Design,
    body_references,
    commit,
    commit_continued,
    design,
    first_step,
    posture_references,
    retire,
    take_commands,
)
from shortcycle.generation.segment import CoMState, Segment, build_segment
from shortcycle.generation.setup import GeneratorSetup
from shortcycle.generation.stage_state import BodyReferences, WholeBodyResult
from shortcycle.generation.state import CycleInputs, CycleReferences, GeneratorState
from shortcycle.generation.step_timing import adjust_timing
from shortcycle.preview.controller import PreviewResult
from shortcycle.references.feet import FeetReference, feet_reference, phase_labels
from shortcycle.references.timeline import Item, next_step
from shortcycle.references.zmp import zmp_reference

Array = NDArray[np.float64]

#: The sections of Fig. 3 timed by :class:`Stopwatch`.
SECTIONS = ("a", "b", "cd", "e", "f", "g", "h", "i")
#: Foot placement adjustments tried within one cycle before the segment is kept.
MAX_ADJUSTMENTS = 3
#: A generation again that changed the worst ZMP error by less than this [m] (5 % of ptor)
#: shows that moving the landing does not help within this cycle (0.25 s steps, whose error
#: comes from the swing itself: 39.6, 38.7, 39.0 mm); where it helps, each try changes the
#: error by 1.7 mm or more (the sudden change: 25.8, 45.1, 15.8 mm). A try expected to change
#: it by less (:func:`expected_change`) is not generated.
STALLED = 0.001
#: A try whose landings move less than this (x, y [m], yaw [rad]: 4 resolutions of the
#: limits' search) is judged by :func:`expected_change` alone, which leaves out what the moved
#: swing adds through the multibody model: measured within 0.6 mm of the real change for
#: moves below 10 mm (0.25 s steps, the pushes), but 1 to 6 mm off for moves of 0.03 to 0.5 m
#: (a push of 29.5 N s); larger moves are always generated.
SMALL_MOVE = (0.01, 0.1)


class Stopwatch:
    """Wall time of the sections of one cycle [ms]."""

    def __init__(self) -> None:
        self.laps: dict[str, float] = {}
        self._last = time.perf_counter()

    def __call__(self, name: str) -> None:
        now = time.perf_counter()
        self.laps[name] = 1e3 * (now - self._last)
        self._last = now


@dataclass(frozen=True)
class Attempt:
    """One generation from a start state.

    Attributes:
        segment: The next 20 ms.
        state: The state after it.
        zmp_errors: The errors the foot placement adjustment checks [m], shape (m, 2), or
            None without the whole-body model: the generated multibody ZMP minus the target
            over the emitted samples and the next few, plus the ZMP change of the measured
            tipping (``CycleInputs.com_deviation``, see :func:`adjustment_shift`).
        model_error_now: The multibody minus cart-table ZMP of this attempt [m], or None.
        laps: Wall time of each section [ms].
    """

    segment: Segment
    state: GeneratorState
    zmp_errors: Array | None
    model_error_now: Array | None
    laps: dict[str, float]


@dataclass(frozen=True)
class Taken:
    """Step (a) of one cycle from a start state.

    Attributes:
        state: The start state with the commands taken.
        events: What (a) reported.
        laps: Its wall time, ``{"a": ms}``.
    """

    state: GeneratorState
    events: tuple[GeneratorEvent, ...]
    laps: dict[str, float]


@dataclass(frozen=True)
class Plan:
    """Steps (a) and (b) of one cycle from a start state.

    Attributes:
        taken: Step (a).
        design: The timeline and the references of (b), and the state with the landing
            book updated (``design.state``).
        laps: Wall time of (a) and (b) [ms].
    """

    taken: Taken
    design: Design
    laps: dict[str, float]


@dataclass(frozen=True)
class Move:
    """The landings of a try of the adjustment, as the region and the limits let them move.

    Attributes:
        reference: The ZMP reference of the try [m], shape (K + N, 2).
        size: The largest landing move, in units of :data:`SMALL_MOVE`.
    """

    reference: Array
    size: float


@dataclass(frozen=True)
class CycleResult:
    """The outcome of :func:`cycle`.

    Attributes:
        segment: The next 20 ms of pattern.
        state: The state after it.
        attempts: Generations run (1 + the adjustments tried).
        laps: Wall time of each section summed over the attempts [ms].
        tries_ms: The cycle's wall time split at the start of each try that generated [ms],
            in order: the first from taking the commands, each adjustment's try from its
            start state (its commands taken, its design again, its generation; one that
            diverged and was dropped too), each up to the next one's start or the end of the
            cycle (so a try the limits made futile, given up before generating, the checks
            and the step timing count with the try before them); they add up to the cycle.
    """

    segment: Segment
    state: GeneratorState
    attempts: int
    laps: dict[str, float]
    tries_ms: tuple[float, ...] = ()


def take(setup: GeneratorSetup, state: GeneratorState, inputs: CycleInputs) -> Taken:
    """Fig. 3 (a) from ``state``: the commands taken, the step in the air aimed at them."""
    lap, events = Stopwatch(), list[GeneratorEvent]()
    t0 = state.t

    def report(kind: EventKind, message: str) -> None:
        events.append(GeneratorEvent(t0, kind, message))

    state = take_commands(setup, retire(setup, state, t0), inputs.commands, report)
    lap("a")
    return Taken(state, tuple(events), lap.laps)


def plan(setup: GeneratorSetup, taken: Taken) -> Plan:
    """Fig. 3 (b) after ``taken``: the timeline and the ZMP reference."""
    lap = Stopwatch()
    planned = design(setup, taken.state)
    lap("b")
    return Plan(taken, planned, {**taken.laps, **lap.laps})


def generate(
    setup: GeneratorSetup, state: GeneratorState, inputs: CycleInputs, planned: Plan | None = None
) -> Attempt:
    """Fig. 3 (a)-(i): the next 20 ms from ``state`` (``planned``: its (a) and (b), if done)."""
    p, g = setup.params.preview, setup.params.gait
    t0 = state.t
    # (a) commands, (b) timeline, ZMP, feet and posture references
    if planned is None:
        planned = plan(setup, take(setup, state, inputs))
    lap, events = Stopwatch(), list(planned.taken.events)

    def report(kind: EventKind, message: str) -> None:
        events.append(GeneratorEvent(t0, kind, message))

    state, references = planned.design.state, planned.design.references
    body = None if setup.stage is None else body_references(setup, state, references.t, references.items)
    lap("b")
    # (c)(d) start state from the whole body at the connection time
    start = None
    com, zh = state.com, state.com_height
    if setup.stage is not None and body is not None and state.stage is not None:
        start = setup.stage.start_state(state.stage, body[0])
        com, zh = CoMState(q=start.com.q, u_prev=state.com.u_prev), start.zh
    lap("cd")
    # (e) preview control for s + tp2, on the reference less the last model error
    main = setup.main.run(zh, com.q, com.u_prev, _main_reference(references.zmp_ref, state))
    lap("e")
    # (f)-(i) multibody ZMP, correction, corrected torso, final ZMP
    whole = None
    if setup.stage is not None and body is not None and start is not None and state.stage is not None:
        whole = setup.stage.run(state.stage, start, body[0], references.zmp_ref, main, lap)
        if whole.clamped and not state.leg_clamped:  # reported when it begins, not every cycle
            report(EventKind.UNREACHABLE, "a leg pose was out of reach or at a joint limit; clamped")
    n = setup.n_segment
    segment = _segment(setup, state, references, main, whole, body, zh)
    state = commit(setup, state, planned.design, t0 + g.cycle - 0.5 * p.dt, report)
    state = replace(
        state,
        t=round((t0 + g.cycle) / p.dt) * p.dt,
        cycles=state.cycles + 1,
        com=CoMState(q=main.q[n].copy(), u_prev=main.u[n - 1].copy()),
        com_height=zh,
        stage=state.stage if whole is None else whole.state,
        references=references,
        events=tuple(events),
        leg_clamped=state.leg_clamped if whole is None else whole.clamped,
    )
    errors = None
    if whole is not None:
        ahead = whole.zmp_ahead - references.zmp_ref[n : n + whole.zmp_ahead.shape[0]]
        errors = np.vstack([segment.zmp_gen - segment.zmp_ref, ahead])  # type: ignore[operator]
        deviation = inputs.com_deviation
        if deviation is not None and np.all(np.isfinite(deviation)):
            errors = errors + setup.main.state_response(zh, deviation, errors.shape[0])
    laps = {name: lap.laps.get(name, 0.0) + planned.laps.get(name, 0.0) for name in SECTIONS}
    return Attempt(segment, state, errors, None if whole is None else whole.model_error_now, laps)


def cycle(setup: GeneratorSetup, state: GeneratorState, inputs: CycleInputs) -> CycleResult:
    """One cycle: :func:`generate`, then, with foot placement adjustment on (Sec. 7), while
    the ZMP error leaves ptor, a landing moved (eqs. 16-20) and the cycle generated again
    from the same start, up to :data:`MAX_ADJUSTMENTS` times. A try whose landings the
    landing region and the free-leg limits let move less than :data:`SMALL_MOVE` is
    generated only if it is expected to change the error by :data:`STALLED`
    (:func:`expected_change`): where the limits hold the landing, the paper's generation
    again would give the same pattern.

    Raises:
        GenerationError: The pattern is not finite; ``state`` stays as it was.
    """
    starts = [time.perf_counter()]  # of each try that generated
    attempt = generate(setup, state, inputs)
    attempts = [attempt]
    shifts: list[LandingShift] = []
    unused: dict[str, float] = {}
    if setup.stage is not None and setup.params.landing.adjust:
        for _ in range(MAX_ADJUSTMENTS):
            shift = adjustment_shift(setup, attempt)
            if shift is None:
                break
            if shifts and abs(shift.error - shifts[-1].error) < STALLED:
                break  # the last generation again left the error where it was: moving on won't help
            began = time.perf_counter()
            start = retry_state(setup, state, attempt, shift)
            taken = take(setup, start, inputs)
            moved = landing_moved(setup, attempt, taken, shift)
            if moved is not None and _futile(setup, state, attempt, start, moved):
                unused = taken.laps
                break  # the region and the limits hold the landing (nearly) where it was
            planned = plan(setup, taken)
            if _futile(setup, state, attempt, start, planned_move(setup, attempt, planned)):
                unused = planned.laps
                break  # the region and the limits leave the landings (nearly) where they were
            retry = generate(setup, start, inputs, planned)
            starts.append(began)
            if not retry.segment.is_finite():
                break  # a try that diverged is dropped: the last finite one stands
            shifts.append(shift)
            attempt = retry
            attempts.append(attempt)
    if not attempt.segment.is_finite():
        raise GenerationError(f"the pattern generated at t = {state.t:.2f} s is not finite")
    errors = attempt.zmp_errors
    worst_vector = np.zeros(2) if errors is None else worst_error(errors)
    worst = float(np.linalg.norm(worst_vector))
    new = replace(attempt.state, zmp_error=worst if math.isfinite(worst) else 0.0)
    if shifts:
        event = GeneratorEvent(
            state.t, EventKind.ADJUSTED, _adjusted_message(setup, attempts[0], attempt, shifts)
        )
        new = replace(new, events=(*new.events, event))
    if setup.stage is not None and math.isfinite(worst):
        samples = 1 if errors is None else errors.shape[0]
        new, timed = adjust_timing(setup, new, worst_vector, inputs.com_deviation, samples)
        if timed:
            new = replace(new, events=(*new.events, *timed))
    laps = {name: sum(a.laps.get(name, 0.0) for a in attempts) + unused.get(name, 0.0) for name in SECTIONS}
    bounds = [*starts, time.perf_counter()]
    tries_ms = tuple(float(ms) for ms in 1e3 * np.diff(bounds))
    return CycleResult(attempt.segment, new, len(attempts), laps, tries_ms)


def adjustment_shift(setup: GeneratorSetup, attempt: Attempt) -> LandingShift | None:
    """The landing shift the ZMP error of ``attempt`` asks for, eqs. (16)-(20).

    The paper checks the next sample; here the emitted samples and the next few of the
    generated motion are checked (a sudden change of the swing shows in the multibody
    ZMP one or two samples later).

    Beyond the paper, with ``CycleInputs.com_deviation`` (the CoM displacement and velocity
    of the robot tipping about a sole edge, measured by the IMU), the ZMP change that preview
    control would make for that start-state change (:meth:`PreviewController.state_response`)
    is part of the errors (:func:`generate` adds it to ``Attempt.zmp_errors``): the
    generation starts from the planned state, but the landing is chosen for the state the
    robot is really in (see the README).
    """
    errors = attempt.zmp_errors
    if errors is None:
        return None
    p = setup.params
    zh = attempt.state.com_height
    if not float(np.add.reduce(errors * errors, axis=1).max()) > p.landing.zmp_tolerance**2:
        return None  # within ptor everywhere (NaN too: the cycle is refused as not finite)
    gains = setup.main.gains(zh)
    _, b, c = setup.main.cart_table(zh)
    t0 = float(attempt.segment.t[0])
    steps = tuple(i for i in attempt.state.committed if isinstance(i, Step) and i.t_end > t0 + 1e-9)
    return placement_adjustment(
        errors,
        p.landing.zmp_tolerance,
        steps,
        t0,
        p.gait.cycle,
        p.preview.dt,
        gains.Gp,
        float(c @ b),
    )


def _futile(
    setup: GeneratorSetup, state: GeneratorState, attempt: Attempt, start: GeneratorState, move: Move
) -> bool:
    """Whether the try ``move`` is small and expected to change the worst error by less than
    :data:`STALLED`."""
    if move.size >= 1.0:
        return False
    return abs(expected_change(setup, state, attempt, start, move.reference)) < STALLED


def _move_size(before: Step, after: Step) -> float:
    """How far a landing moved, in units of :data:`SMALL_MOVE`."""
    a, b = before.target, after.target
    return max(math.hypot(b.x - a.x, b.y - a.y) / SMALL_MOVE[0], abs(b.yaw - a.yaw) / SMALL_MOVE[1])


def planned_move(setup: GeneratorSetup, attempt: Attempt, planned: Plan) -> Move:
    """The try ``planned`` against ``attempt``: its ZMP reference and its largest landing move."""
    before = attempt.state.references
    steps = {} if before is None else {setup.key(i.t_begin): i for i in before.items if isinstance(i, Step)}
    size = 0.0
    for item in planned.design.references.items:
        if isinstance(item, Step) and setup.key(item.t_begin) in steps:
            size = max(size, _move_size(steps[setup.key(item.t_begin)], item))
    return Move(planned.design.references.zmp_ref, size)


def expected_change(
    setup: GeneratorSetup, state: GeneratorState, attempt: Attempt, start: GeneratorState, after: Array
) -> float:
    """The change of the worst ZMP error [m] that generating again from ``start``, on the
    ZMP reference ``after`` [m] (K + N, 2), would make to ``attempt`` (generated from
    ``state``), by the main pass's response to the change of its reference (the landings as
    the region and the limits let them move, and the model error of the attempt): eqs.
    (16)-(17) for every previewed sample at once, on the samples the adjustment checks.

    It leaves out what the moved swing adds through the multibody model (see
    :data:`SMALL_MOVE`). Measured against the tries generated on ``quick-steps`` (91 tries,
    landings held back by the limits): 0.03 mm apart at the median, 0.26 mm at most."""
    errors, before = attempt.zmp_errors, attempt.state.references
    if errors is None or before is None:
        return 0.0
    change = _main_reference(after, start) - _main_reference(before.zmp_ref, state)
    m = errors.shape[0]
    response = setup.main.reference_response(attempt.state.com_height, change, m)
    moved = errors + response - (after[:m] - before.zmp_ref[:m])
    return float(np.linalg.norm(worst_error(moved)) - np.linalg.norm(worst_error(errors)))


def landing_moved(setup: GeneratorSetup, attempt: Attempt, taken: Taken, shift: LandingShift) -> Move | None:
    """The ZMP reference [m] of ``attempt`` with the landing that ``shift`` moves placed as
    the region and the free-leg limits let the try (its step (a), ``taken``) place it, the
    reference shifted with it from its touch-down on (as eq. 18 has it: the steps after it
    follow it); None if that step is neither the one in the air nor the next. Only that step
    is planned: the one in the air is (a)'s, the next the first step of (b)."""
    before = attempt.state.references
    key = setup.key(shift.t_begin)
    step = taken.state.committed[-1] if taken.state.committed else None
    if not isinstance(step, Step) or setup.key(step.t_begin) != key:
        step = first_step(setup, taken.state)
    if before is None or step is None or setup.key(step.t_begin) != key:
        return None
    planned = _landing(setup, attempt, key)
    if planned is None:
        return None
    dt = setup.params.preview.dt
    l = max(round((step.t_land - taken.state.t) / dt), 1)
    after = before.zmp_ref.copy()
    after[l:] += (step.target.x - planned.target.x, step.target.y - planned.target.y)
    return Move(after, _move_size(planned, step))


def retry_state(
    setup: GeneratorSetup, state: GeneratorState, attempt: Attempt, shift: LandingShift
) -> GeneratorState:
    """The start of the cycle generated again: ``state`` with the attempt's landing offsets
    plus ``shift``, and the model error of the attempt's own motion (the one kept from the
    last cycle belongs to the swing before the change)."""
    book = state.book.with_offsets(attempt.state.book.offsets)
    book = book.added_offset(setup.key(shift.t_begin), float(shift.shift[0]), float(shift.shift[1]))
    stage = state.stage
    if stage is not None and attempt.model_error_now is not None:
        stage = replace(stage, model_error=attempt.model_error_now)
    return replace(state, book=book, stage=stage)


def _landing(setup: GeneratorSetup, attempt: Attempt, key: int) -> Step | None:
    """The step of ``key`` in the timeline of ``attempt``, or None."""
    references = attempt.state.references
    items = () if references is None else references.items
    for item in items:
        if isinstance(item, Step) and setup.key(item.t_begin) == key:
            return item
    return None


def _adjusted_message(
    setup: GeneratorSetup, first: Attempt, last: Attempt, shifts: list[LandingShift]
) -> str:
    """What the adjustment of one cycle took: for each step moved, its landing before and
    after (the landing region and the free-leg limits may take less than was asked)."""
    size = shifts[0].error  # the error of the cycle as first generated
    parts = []
    for key in dict.fromkeys(setup.key(s.t_begin) for s in shifts):
        before, after = _landing(setup, first, key), _landing(setup, last, key)
        if before is None or after is None:
            continue
        dx, dy = after.target.x - before.target.x, after.target.y - before.target.y
        parts.append(
            f"{after.swing_side.value} landing moved by ({1e3 * dx:.1f}, {1e3 * dy:.1f}) mm "
            f"to ({after.target.x:.3f}, {after.target.y:.3f})"
        )
    taken = "; ".join(parts) if parts else "no landing could move"
    tries = f"{len(shifts)} {'try' if len(shifts) == 1 else 'tries'}"
    return f"ZMP error {1e3 * size:.1f} mm: {taken} ({tries})"


def _main_reference(zmp_ref: Array, state: GeneratorState) -> Array:
    """The main pass's ZMP reference: the target less the last cycle's model error."""
    if state.stage is None or state.stage.model_error is None:
        return zmp_ref
    d = state.stage.model_error
    reference = zmp_ref.copy()
    reference[: d.shape[0]] -= d
    return reference


def _segment(
    setup: GeneratorSetup,
    state: GeneratorState,
    references: CycleReferences,
    main: PreviewResult,
    whole: WholeBodyResult | None,
    body: tuple[BodyReferences, FeetReference] | None,
    zh: float,
) -> Segment:
    """The emitted samples of a generated cycle (their feet and posture sampled with the
    whole-body references ``body``, or here without the whole-body model)."""
    n = setup.n_segment
    t = references.t[:n]
    if body is None:
        feet = feet_reference(references.items, state.feet, t, setup.params.gait.step_height)
        rpy, upper = posture_references(state, t, feet.pose)
    else:
        feet, rpy, upper = body[1], body[0].rpy, body[0].upper
    zeros = np.zeros(n)
    return build_segment(
        landings=commanded_landings(setup, state, references.items, feet.pose),
        t=t,
        phase=tuple(phase_labels(references.items, t)),
        feet=feet.pose,
        feet_velocity=feet.velocity,
        torso_rpy=rpy,
        upper_joints=upper,
        com=np.column_stack([main.q[:n, 0, :], np.full(n, zh)]) if whole is None else whole.com,
        com_velocity=np.column_stack([main.q[:n, 1, :], zeros]),
        com_acceleration=np.column_stack([main.q[:n, 2, :], zeros]),
        zmp_ref=references.zmp_ref,
        zmp_cart=main.p,
        jerk=main.u,
        q=None if whole is None else whole.q,
        zmp_gen=None if whole is None else whole.zmp_gen,
        zmp_main=None if whole is None else whole.zmp_main,
        correction=None if whole is None else whole.correction,
    )


def commanded_landings(
    setup: GeneratorSetup, state: GeneratorState, items: tuple[Item, ...], feet: Array
) -> Array:
    """For each foot (left, right) the landing the upper layer commanded for its next step
    in ``items`` (x, y [m], yaw [rad]; before the adjustment, the region and the limits), or
    its pose at the first sample of ``feet`` (x, y, z, yaw per foot) where it has none;
    shape (2, 3)."""
    out = np.array(feet[0][:, [0, 1, 3]], dtype=float)
    for k, side in enumerate(Side):
        step = next_step(items, side, state.t)
        if step is not None:
            pose = state.book.commanded_landing(setup.key(step.t_begin)) or step.target
            out[k] = (pose.x, pose.y, pose.yaw)
    return out


def continuation(setup: GeneratorSetup, state: GeneratorState) -> tuple[Segment, GeneratorState]:
    """The next cycle from the last cycle's plan, for when a generation fails or is late:
    its torso over the 0.72 s ahead, the feet and upper body as designed then, the legs by
    IK; the multibody ZMP is not recomputed (the reference stands in for it). The plan's
    items that begin in the cycle are fixed (:func:`commit_continued`), and the stage's
    plan, its model error and the main pass's jerk move on by the cycle, so that the cycle
    after starts as it would after a generated one.

    Raises:
        GenerationError: There is no plan to continue.
    """
    references = state.references
    if setup.stage is None or state.stage is None or state.stage.plan is None or references is None:
        raise GenerationError("no previous plan to continue")
    p, g = setup.params.preview, setup.params.gait
    n, t0 = setup.n_segment, state.t
    t: Array = np.asarray(t0 + p.dt * np.arange(n + 1), dtype=np.float64)
    body, feet = body_references(setup, state, t, references.items)
    q, stage = setup.stage.continued(state.stage, body)
    assert stage.plan is not None  # continued from one
    zmp = zmp_reference(references.items, t)
    zeros = np.zeros((n, 3))
    segment = build_segment(
        landings=commanded_landings(setup, state, references.items, feet.pose),
        t=t[:n],
        phase=tuple(phase_labels(references.items, t[:n])),
        feet=feet.pose,
        feet_velocity=feet.velocity,
        torso_rpy=body.rpy,
        upper_joints=body.upper,
        com=setup.stage.body.coms(q[:n]),
        com_velocity=zeros,
        com_acceleration=zeros,
        zmp_ref=zmp,
        zmp_cart=zmp,
        jerk=zeros[:, :2],
        q=q,
        zmp_gen=zmp,
        zmp_main=zmp,
        correction=zeros[:, :2],
    )
    events = [
        GeneratorEvent(t0, EventKind.CONTINUED, "generation failed or was late: the previous plan goes on")
    ]

    def report(kind: EventKind, message: str) -> None:
        events.append(GeneratorEvent(t0, kind, message))

    state = commit_continued(setup, state, t0 + g.cycle - 0.5 * p.dt, report)
    state = retire(setup, state, t0 + g.cycle)
    return segment, replace(
        state,
        t=round((t0 + g.cycle) / p.dt) * p.dt,
        cycles=state.cycles + 1,
        # the main pass starts from the jerk the plan had before the next cycle (its start
        # state comes from the whole body, step (c)(d))
        com=CoMState(q=state.com.q, u_prev=stage.plan.jerk[n - 1].copy()),
        stage=stage,
        events=tuple(events),
    )


def shift_torso(
    setup: GeneratorSetup, state: GeneratorState, delta_xy: Array, velocity_xy: Array | None = None
) -> GeneratorState:
    """``state`` with the start of the next cycle shifted by the sensor-feedback torso
    correction predicted at the connection time (eq. 15): ``delta_xy`` [m] (method 1),
    and ``velocity_xy`` [m/s] (method 2), world frame, each shape (2,)."""
    if setup.stage is None or state.stage is None:
        raise InputError("torso correction", "needs the whole-body model")
    delta = _vector2("delta_xy", delta_xy)
    velocity = np.zeros(2) if velocity_xy is None else _vector2("velocity_xy", velocity_xy)
    return replace(state, stage=setup.stage.shifted(state.stage, delta, velocity))


def _vector2(name: str, value: object) -> Array:
    """``value`` as a finite (x, y) array, or an :class:`InputError` naming ``name``."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(name, f"must be two numbers (x, y), got {value!r}") from exc
    if a.shape != (2,):
        raise InputError(name, f"must have shape (2,), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(name, f"must be finite, got {a.tolist()}")
    return a
