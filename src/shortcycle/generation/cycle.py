"""One generation cycle, paper Fig. 3: ``(state, inputs) -> (segment, new state)``.

:func:`generate` is Fig. 3 (a)-(i) from one start; :func:`cycle` adds the foot
placement adjustment of Sec. 7, generating again from the same start with a landing
moved (nothing of the start state changes, so a discarded attempt leaves no trace);
:func:`shortcycle.generation.continuation.continuation` continues the last plan when a
generation fails or is late. After the adjustment, :mod:`.step_timing` may bring touch-downs
forward (beyond the paper).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from shortcycle.events import EventKind, GeneratorEvent
from shortcycle.exceptions import GenerationError
from shortcycle.generation.adjustment import LandingShift, worst_error
from shortcycle.generation.continuation import commanded_landings
from shortcycle.generation.design import (
    Design,
    body_references,
    commit,
    design,
    posture_references,
    retire,
    take_commands,
)
from shortcycle.generation.segment import CoMState, Segment, build_segment
from shortcycle.generation.setup import GeneratorSetup
from shortcycle.generation.stage_state import BodyReferences, WholeBodyResult
from shortcycle.generation.state import CycleInputs, CycleReferences, GeneratorState, main_reference
from shortcycle.generation.step_timing import adjust_timing
from shortcycle.generation.tries import (
    PREDICTED_MOVE,
    STALLED,
    adjusted_message,
    adjustment_shift,
    futile,
    landing_moved,
    planned_move,
    predicted_errors,
    retry_state,
)
from shortcycle.preview.controller import PreviewResult
from shortcycle.references.feet import FeetReference, feet_reference, phase_labels

Array = NDArray[np.float64]

#: The sections of Fig. 3 timed by :class:`Stopwatch`.
SECTIONS = ("a", "b", "cd", "e", "f", "g", "h", "i")
#: Foot placement adjustments tried within one cycle before the segment is kept.
MAX_ADJUSTMENTS = 3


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
    main = setup.main.run(zh, com.q, com.u_prev, main_reference(references.zmp_ref, state))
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
    the ZMP error leaves ptor, a landing moved (eqs. 16-20, :func:`adjust`) and the cycle
    generated again from the same start. After the adjustment, :mod:`.step_timing` may bring
    the touch-down forward.

    Raises:
        GenerationError: The pattern is not finite; ``state`` stays as it was.
    """
    starts = [time.perf_counter()]  # of each generation and the tries before it
    attempt = generate(setup, state, inputs)
    adjusted = Adjusted([attempt], [], {}, False)
    if setup.stage is not None and setup.params.landing.adjust:
        adjusted = adjust(setup, state, inputs, attempt, starts)
    attempts, shifts = adjusted.attempts, adjusted.shifts
    attempt = attempts[-1]
    if not attempt.segment.is_finite():
        raise GenerationError(f"the pattern generated at t = {state.t:.2f} s is not finite")
    errors = attempt.zmp_errors
    worst_vector = np.zeros(2) if errors is None else worst_error(errors)
    worst = float(np.linalg.norm(worst_vector))
    new = replace(attempt.state, zmp_error=worst if math.isfinite(worst) else 0.0)
    if len(attempts) > 1:
        message = adjusted_message(setup, attempts[0], attempt, shifts, len(attempts) - 1)
        new = replace(new, events=(*new.events, GeneratorEvent(state.t, EventKind.ADJUSTED, message)))
    if adjusted.stopped:
        cut = f"ZMP error {1e3 * worst:.1f} mm: the deadline left no time to generate again"
        new = replace(new, events=(*new.events, GeneratorEvent(state.t, EventKind.TRIES_CUT, cut)))
    if setup.stage is not None and math.isfinite(worst):
        samples = 1 if errors is None else errors.shape[0]
        new, timed = adjust_timing(setup, new, worst_vector, inputs.com_deviation, samples)
        if timed:
            new = replace(new, events=(*new.events, *timed))
    laps = _added(adjusted.spent, *(a.laps for a in attempts))
    bounds = [*starts, time.perf_counter()]
    tries_ms = tuple(float(ms) for ms in 1e3 * np.diff(bounds))
    return CycleResult(attempt.segment, new, len(attempts), laps, tries_ms)


@dataclass(frozen=True)
class Adjusted:
    """What :func:`adjust` did in one cycle.

    Attributes:
        attempts: The generations kept, in order: the first, then each generated again.
        shifts: The landing shifts that the last of them took, in order.
        spent: Wall time of the tries' steps (a) and (b) not in an attempt's laps [ms].
        stopped: Whether the deadline left no time to generate again.
    """

    attempts: list[Attempt]
    shifts: list[LandingShift]
    spent: dict[str, float]
    stopped: bool


def adjust(
    setup: GeneratorSetup, state: GeneratorState, inputs: CycleInputs, first: Attempt, starts: list[float]
) -> Adjusted:
    """Foot placement adjustment, Sec. 7, for ``first`` (generated from ``state``): while the
    ZMP error leaves ptor, up to :data:`MAX_ADJUSTMENTS` tries, each the landing shift of
    eqs. (16)-(20) placed by the landing region and the free-leg limits (Sec. 6: step (a)
    from the start moved, then the step moved planned alone, :func:`landing_moved`, or the
    whole timeline (b) for a later step or a move of :data:`SMALL_MOVE` or more).

    A try whose landing moved less than :data:`PREDICTED_MOVE` is not generated at once: its
    errors are predicted by the main pass (:func:`predicted_errors`) and the next try starts
    from them; the last such landing is then generated (the paper's generation again, with
    the whole multibody model). A larger move (a push, a sudden change of the command),
    whose swing changes the multibody ZMP by more than the prediction holds, is generated at
    once. A try whose landings moved less than :data:`SMALL_MOVE` and that is expected to
    change the error by less than :data:`STALLED` ends the adjustment (:func:`futile`):
    where the limits hold the landing, generating again would give the same pattern.

    With ``inputs.deadline``, no generation's tries are started if they would end after it,
    taking as long as the longest generation so far (``starts``: when each began, appended
    to); ``stopped`` says so. A generation that diverged is dropped: the last finite stands.
    """
    attempts, shifts, spent = [first], list[LandingShift](), dict[str, float]()
    attempt, origin, kept = first, state, 0  # the last generation, its start, its shifts
    pending: Found | None = None  # the last landing tried on predicted errors, not generated
    predicted, began = first.zmp_errors, 0.0
    for _ in range(MAX_ADJUSTMENTS):
        shift = adjustment_shift(setup, attempt, predicted)
        if shift is None:
            break
        if shifts and abs(shift.error - shifts[-1].error) < STALLED:
            break  # the last landing left the error where it was: moving on won't help
        if pending is None:
            if _past_deadline(inputs.deadline, starts):
                return Adjusted(attempts, shifts[:kept], spent, True)
            began = time.perf_counter()
        candidate = retry_state(setup, state, attempt, shift, None if pending is None else pending.tried)
        taken = take(setup, candidate, inputs)
        moved, planned = landing_moved(setup, attempt, taken, shift), None
        if moved is None or moved.size >= 1.0:  # a later step, or a large move: designed whole
            planned = plan(setup, taken)
            moved = planned_move(setup, attempt, planned)
        if futile(setup, origin, attempt, candidate, moved):
            spent = _added(spent, taken.laps if planned is None else planned.laps)
            break  # the region and the limits hold the landing (nearly) where it was
        spent = spent if pending is None else _added(spent, pending.laps)
        shifts.append(shift)
        if moved.size < PREDICTED_MOVE:
            pending = Found(candidate, moved.state or taken.state, taken, planned)
            predicted = predicted_errors(setup, origin, attempt, candidate, moved.reference)
            continue
        pending = None
        retry = generate(setup, candidate, inputs, planned or plan(setup, taken))
        starts.append(began)
        if not retry.segment.is_finite():
            return Adjusted(attempts, shifts[:kept], spent, False)
        attempts.append(retry)
        attempt, origin, kept, predicted = retry, candidate, len(shifts), retry.zmp_errors
    if pending is not None:
        candidate, planned = pending.start, pending.planned or plan(setup, pending.taken)
        if futile(setup, origin, attempt, candidate, planned_move(setup, attempt, planned)):
            return Adjusted(attempts, shifts[:kept], _added(spent, planned.laps), False)
        retry = generate(setup, candidate, inputs, planned)
        starts.append(began)
        if retry.segment.is_finite():
            attempts.append(retry)
            kept = len(shifts)
    return Adjusted(attempts, shifts[:kept], spent, False)


@dataclass(frozen=True)
class Found:
    """A landing that :func:`adjust` tried on predicted errors.

    Attributes:
        start: The start state of its try.
        tried: That state as the try left it (the adjustment held within the landing
            region), where the next try starts from.
        taken: Its step (a).
        planned: Its steps (a) and (b), if designed.
    """

    start: GeneratorState
    tried: GeneratorState
    taken: Taken
    planned: Plan | None

    @property
    def laps(self) -> dict[str, float]:
        """Wall time of its steps [ms]."""
        return self.taken.laps if self.planned is None else self.planned.laps


def _added(*laps: dict[str, float]) -> dict[str, float]:
    """The sum of the wall times ``laps`` of each section [ms]."""
    return {name: sum(lap.get(name, 0.0) for lap in laps) for name in SECTIONS}


def _past_deadline(deadline: float | None, starts: list[float]) -> bool:
    """Whether a try started now would end after ``deadline`` (monotonic [s]) if it took as
    long as the longest so far (``starts``: when each began, perf_counter [s]; the last one
    runs up to now)."""
    if deadline is None:
        return False
    now = time.perf_counter()
    longest = max(b - a for a, b in zip(starts, [*starts[1:], now], strict=True))
    return time.monotonic() + longest > deadline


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
