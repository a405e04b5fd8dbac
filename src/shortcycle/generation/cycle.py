"""One generation cycle, paper Fig. 3: ``(state, inputs) -> (segment, new state)``.

:func:`~shortcycle.generation.attempt.generate` is Fig. 3 (a)-(i) from one start
(:mod:`.attempt`); :func:`cycle` adds the foot
placement adjustment of Sec. 7 (:func:`adjust`), generating again from the same start with
a landing moved, found on predicted errors where it moves little (nothing of the start
state changes, so a discarded attempt leaves no trace);
:func:`shortcycle.generation.continuation.continuation` continues the last plan when a
generation fails or is late. After the adjustment, :mod:`.step_timing` may bring touch-downs
forward (beyond the paper).
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from shortcycle.events import EventKind, GeneratorEvent
from shortcycle.exceptions import GenerationError
from shortcycle.generation.adjustment import LandingShift, worst_error, worst_size
from shortcycle.generation.attempt import SECTIONS, Attempt, Plan, Stopwatch, Taken, generate, plan, take
from shortcycle.generation.segment import Segment
from shortcycle.generation.setup import GeneratorSetup
from shortcycle.generation.state import CycleInputs, GeneratorState
from shortcycle.generation.step_timing import adjust_timing
from shortcycle.generation.tries import (
    PREDICTED_MOVE,
    SMALL_MOVE,
    STALLED,
    adjusted_message,
    adjustment_shift,
    futile,
    landing_moved,
    planned_move,
    predicted_errors,
    retry_state,
)

__all__ = [
    "MAX_ADJUSTMENTS",
    "SECTIONS",
    "Adjusted",
    "Attempt",
    "CycleResult",
    "Found",
    "Plan",
    "Stopwatch",
    "Taken",
    "adjust",
    "cycle",
    "generate",
    "plan",
    "take",
]

Array = NDArray[np.float64]

#: Foot placement adjustments tried within one cycle before the segment is kept.
MAX_ADJUSTMENTS = 3


@dataclass(frozen=True)
class CycleResult:
    """The outcome of :func:`cycle`.

    Attributes:
        segment: The next 20 ms of pattern.
        state: The state after it.
        attempts: Generations run (1 + the generations again of the adjustment, one it
            dropped as unreliable too: it ran).
        laps: Wall time of each section summed over the attempts and the tries [ms].
        tries_ms: The cycle's wall time split at the start of each generation [ms], in
            order: the first from taking the commands, each generation again from the start
            of the first try that led to it (the tries on predicted errors before it, their
            commands taken and their designs, its generation; one that diverged and was
            dropped too), each up to the next one's start or the end of the cycle (so tries
            given up before generating, the checks and the step timing count with the
            generation before them); they add up to the cycle.
    """

    segment: Segment
    state: GeneratorState
    attempts: int
    laps: dict[str, float]
    tries_ms: tuple[float, ...] = ()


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
    adjusted = Adjusted([attempt], [], {}, False, 0)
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
    tries_ms = tuple(1e3 * (end - begin) for begin, end in itertools.pairwise(bounds))
    return CycleResult(attempt.segment, new, len(attempts) + adjusted.dropped, laps, tries_ms)


@dataclass(frozen=True)
class Adjusted:
    """What :func:`adjust` did in one cycle.

    Attributes:
        attempts: The generations kept, in order: the first, then each generated again.
        shifts: The landing shifts that the last of them took, in order.
        spent: Wall time of the tries' steps (a) and (b) not in an attempt's laps [ms].
        stopped: Whether the deadline left no time to generate again.
        dropped: Generations again that ran and were dropped (:func:`_unreliable`).
    """

    attempts: list[Attempt]
    shifts: list[LandingShift]
    spent: dict[str, float]
    stopped: bool
    dropped: int = 0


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
    to); ``stopped`` says so. A generation that diverged is dropped: the last finite stands;
    so is one whose legs left their reach where the last one's were within it
    (:func:`_unreliable`), and the adjustment ends there.
    """
    attempts, shifts, spent = [first], list[LandingShift](), dict[str, float]()
    attempt, origin, kept = first, state, 0  # the last generation, its start, its shifts

    def done(laps: dict[str, float], stopped: bool = False, dropped: int = 0) -> Adjusted:
        """What was done: the generations kept, the shifts the last one took."""
        return Adjusted(attempts, shifts[:kept], laps, stopped, dropped)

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
                return done(spent, True)
            began = time.perf_counter()
        candidate = retry_state(setup, state, attempt, shift, None if pending is None else pending.tried)
        taken = take(setup, candidate, inputs)
        moved, planned = landing_moved(setup, attempt, taken, shift), None
        if moved is None or moved.size >= 1.0:  # a later step, or a large move: designed whole
            planned = plan(setup, taken)
            moved = planned_move(setup, attempt, planned)
        errors = None
        if moved.size < PREDICTED_MOVE:
            errors = predicted_errors(setup, origin, attempt, candidate, moved.reference)
        tried = Found(candidate, moved.state, taken, planned, moved.reference, errors)
        if futile(setup, origin, attempt, candidate, moved, errors):
            spent = _added(spent, tried.laps)
            break  # the region and the limits hold the landing (nearly) where it was
        if pending is not None and pending.holds(tried):
            spent = _added(spent, tried.laps)
            break  # the limits hold it where the last try put it: that one stands
        spent = spent if pending is None else _added(spent, pending.laps)
        shifts.append(shift)
        if tried.predicted is not None:
            pending, predicted = tried, tried.predicted
            continue
        pending = None
        if _past_deadline(inputs.deadline, starts):
            return done(_added(spent, tried.laps), True)
        retry = generate(setup, candidate, inputs, planned or plan(setup, taken))
        starts.append(began)
        if _unreliable(attempt, retry):
            return done(_added(spent, retry.laps), dropped=1)
        attempts.append(retry)
        attempt, origin, kept, predicted = retry, candidate, len(shifts), retry.zmp_errors
    if pending is not None:
        planned = pending.planned or plan(setup, pending.taken)
        if futile(setup, origin, attempt, pending.start, planned_move(setup, attempt, planned)):
            return done(_added(spent, planned.laps))
        if _past_deadline(inputs.deadline, starts):
            return done(_added(spent, planned.laps), True)
        retry = generate(setup, pending.start, inputs, planned)
        starts.append(began)
        if _unreliable(attempt, retry):
            return done(_added(spent, retry.laps), dropped=1)
        attempts.append(retry)
        kept = len(shifts)
    return done(spent)


@dataclass(frozen=True)
class Found:
    """A landing that :func:`adjust` tried on predicted errors.

    Attributes:
        start: The start state of its try.
        tried: That state as the try left it (the adjustment held within the landing
            region), where the next try starts from.
        taken: Its step (a).
        planned: Its steps (a) and (b), if designed.
        reference: Its ZMP reference [m], shape (K + N, 2), as the landing moved leaves it.
        predicted: The ZMP errors [m] predicted for it (m, 2), or None if it is generated.
    """

    start: GeneratorState
    tried: GeneratorState
    taken: Taken
    planned: Plan | None
    reference: Array
    predicted: Array | None

    @property
    def laps(self) -> dict[str, float]:
        """Wall time of its steps [ms]."""
        return self.taken.laps if self.planned is None else self.planned.laps

    def holds(self, other: Found) -> bool:
        """Whether ``other``, the try after this one, leaves the landing (nearly) where this one
        put it (its ZMP reference within :data:`SMALL_MOVE`) and the predicted worst error
        within :data:`STALLED` of this one's: the free-leg limits hold it there, and taking
        ``other`` would only add to the landing's offset what the limits do not let it take."""
        if self.predicted is None or other.predicted is None:
            return False
        apart = float(np.max(np.abs(other.reference - self.reference)))
        return (
            apart < SMALL_MOVE[0] and abs(worst_size(other.predicted) - worst_size(self.predicted)) < STALLED
        )


def _unreliable(kept: Attempt, retry: Attempt) -> bool:
    """Whether the generation again ``retry`` is not to be taken over ``kept``, the last one
    taken: it diverged, or the landing it tried took a leg out of its reach (the IK clamped
    it) where ``kept``'s legs were within it. A clamped leg's joints jump between samples,
    and the multibody ZMP of that motion is not the robot's: measured off by metres after a
    push (the README's push map section), errors the next tries would answer with shifts
    of metres."""
    return not retry.segment.is_finite() or (retry.state.leg_clamped and not kept.state.leg_clamped)


def _added(*laps: dict[str, float]) -> dict[str, float]:
    """The sum of the wall times ``laps`` of each section [ms]."""
    return {name: sum(lap.get(name, 0.0) for lap in laps) for name in SECTIONS}


def _past_deadline(deadline: float | None, starts: list[float]) -> bool:
    """Whether a generation (with its tries) started now would end after ``deadline``
    (monotonic [s]) if it took as long as the longest so far (``starts``: when each began,
    perf_counter [s]; the last one runs up to now)."""
    if deadline is None:
        return False
    now = time.perf_counter()
    longest = max(b - a for a, b in zip(starts, [*starts[1:], now], strict=True))
    return time.monotonic() + longest > deadline
