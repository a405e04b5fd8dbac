"""The tries of Sec. 7 within one cycle: the landing shift an attempt's ZMP error asks for
(eqs. 16-20, :mod:`.adjustment`), where the landing region and the free-leg limits let the
landing go, the errors a try would give predicted by the main pass, whether a try is worth
generating, and the start state it is generated from. :func:`shortcycle.generation.cycle.adjust`
runs them."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from shortcycle.footsteps.landing_book import LandingBook
from shortcycle.footsteps.step import Step
from shortcycle.generation.adjustment import LandingShift, placement_adjustment, worst_size
from shortcycle.generation.design import evolve, first_step
from shortcycle.generation.setup import GeneratorSetup
from shortcycle.generation.state import GeneratorState, main_reference

if TYPE_CHECKING:  # the cycle runs the tries
    from shortcycle.generation.attempt import Attempt, Plan, Taken

Array = NDArray[np.float64]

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
#: (a push of 29.5 N s); larger moves are always designed whole and tried (on predicted
#: errors below :data:`PREDICTED_MOVE`, generated above it).
SMALL_MOVE = (0.01, 0.1)
#: A try whose landings move less than this (in units of :data:`SMALL_MOVE`: 3 cm, 0.3 rad)
#: is tried on the errors the main pass predicts, and only the last such try is generated;
#: a larger one is generated at once (see :func:`shortcycle.generation.cycle.adjust`). The
#: quick side steps move their landings by up to 22 mm a try; the pushes and the sudden
#: change by 0.05 to 0.45 m, where the prediction leaves out several mm.
PREDICTED_MOVE = 3.0


@dataclass(frozen=True)
class Move:
    """The landings of a try of the adjustment, as the region and the limits let them move.

    Attributes:
        reference: The ZMP reference of the try [m], shape (K + N, 2).
        size: The largest landing move, in units of :data:`SMALL_MOVE`.
        state: The try's start state as the move leaves it (its landing book holding the
            adjustment within the landing region, as the design does).
    """

    reference: Array
    size: float
    state: GeneratorState


def adjustment_shift(
    setup: GeneratorSetup, attempt: Attempt, errors: Array | None = None
) -> LandingShift | None:
    """The landing shift the ZMP error of ``attempt`` asks for, eqs. (16)-(20) (``errors``
    [m], shape (m, 2): the errors predicted for a try on it instead, see :func:`predicted_errors`).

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
    if errors is None:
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
        # the step that begins as the one in progress ends, if any (none: the walk stops)
        _landing(setup, attempt, setup.key(steps[-1].t_end)) if steps else None,
    )


def futile(
    setup: GeneratorSetup,
    state: GeneratorState,
    attempt: Attempt,
    start: GeneratorState,
    move: Move,
    predicted: Array | None = None,
) -> bool:
    """Whether the try ``move`` is small and expected to change the worst error by less than
    :data:`STALLED` (``predicted``: its errors from :func:`predicted_errors`, if known)."""
    if move.size >= 1.0:
        return False
    if predicted is None or attempt.zmp_errors is None:
        return abs(expected_change(setup, state, attempt, start, move.reference)) < STALLED
    return abs(worst_size(predicted) - worst_size(attempt.zmp_errors)) < STALLED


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
    return Move(planned.design.references.zmp_ref, size, planned.design.state)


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
    errors = attempt.zmp_errors
    moved = predicted_errors(setup, state, attempt, start, after)
    if errors is None or moved is None:
        return 0.0
    return worst_size(moved) - worst_size(errors)


def predicted_errors(
    setup: GeneratorSetup, state: GeneratorState, attempt: Attempt, start: GeneratorState, after: Array
) -> Array | None:
    """The ZMP errors [m] (m, 2) that generating again from ``start`` on the ZMP reference
    ``after`` would give, predicted from those of ``attempt`` (generated from ``state``) by
    the main pass's response to the change of its reference (see :func:`expected_change`);
    None without the attempt's errors."""
    errors, before = attempt.zmp_errors, attempt.state.references
    if errors is None or before is None:
        return None
    change = main_reference(after, start) - main_reference(before.zmp_ref, state)
    m = errors.shape[0]
    response = setup.main.reference_response(attempt.state.com_height, change, m)
    return np.asarray(errors + response - (after[:m] - before.zmp_ref[:m]))


def landing_moved(setup: GeneratorSetup, attempt: Attempt, taken: Taken, shift: LandingShift) -> Move | None:
    """The ZMP reference [m] of ``attempt`` with the landing that ``shift`` moves placed as
    the region and the free-leg limits let the try (its step (a), ``taken``) place it, the
    reference shifted with it from its touch-down on (as eq. 18 has it: the steps after it
    follow it); None if that step is neither the one in the air nor the next. Only that step
    is planned: the one in the air is (a)'s, the next the first step of (b)."""
    before = attempt.state.references
    key = setup.key(shift.t_begin)
    step = taken.state.committed[-1] if taken.state.committed else None
    state = taken.state
    if not isinstance(step, Step) or setup.key(step.t_begin) != key:
        first = first_step(setup, taken.state)
        step = None if first is None else first.step
        if first is not None and first.held is not None:  # as the design records it
            state = evolve(state, book=state.book.with_records((), ((first.key, first.held),)))
    if before is None or step is None or setup.key(step.t_begin) != key:
        return None
    planned = _landing(setup, attempt, key)
    if planned is None:
        return None
    dt = setup.params.preview.dt
    l = max(round((step.t_land - taken.state.t) / dt), 1)
    after = before.zmp_ref.copy()
    after[l:] += (step.target.x - planned.target.x, step.target.y - planned.target.y)
    return Move(after, _move_size(planned, step), state)


def retry_state(
    setup: GeneratorSetup,
    state: GeneratorState,
    attempt: Attempt,
    shift: LandingShift,
    tried: GeneratorState | None = None,
) -> GeneratorState:
    """The start of the cycle generated again: ``state`` with the attempt's landing offsets
    (or those of the try ``tried``) plus ``shift``, and the model error of the attempt's own
    motion (the one kept from the last cycle belongs to the swing before the change)."""
    offsets = attempt.state.book.offsets if tried is None else tried.book.offsets
    key = setup.key(shift.t_begin)
    book = state.book.with_offsets(offsets)
    if book.offset(key) is None:  # the shift moves the landing from where it is placed
        book = _placed_offset(setup, attempt, key, book)
    book = book.added_offset(key, float(shift.shift[0]), float(shift.shift[1]))
    stage = state.stage
    if stage is not None and attempt.model_error_now is not None:
        stage = replace(stage, model_error=attempt.model_error_now)
    return replace(state, book=book, stage=stage)


def _placed_offset(setup: GeneratorSetup, attempt: Attempt, key: int, book: LandingBook) -> LandingBook:
    """``book`` with the offset of step ``key`` from its commanded landing to where the
    landing region places it, if that is elsewhere (by more than 1 um): a commanded landing
    beyond the region (the steps after a push, planned from where the feet were) lands on
    its edge, and a shift added to the commanded landing would move the landing only once
    it brought that command inside. (Where the free-leg limits hold a landing back, they
    do so again on the landing shifted: their share is not an offset.)"""
    step, commanded = _landing(setup, attempt, key), attempt.state.book.commanded_landing(key)
    if step is None or commanded is None:
        return book
    placed, _ = setup.rules.clamp(commanded, step.support, step.swing_side)
    dx, dy = placed.x - commanded.x, placed.y - commanded.y
    if math.hypot(dx, dy) <= 1e-6:
        return book
    return book.with_offset(key, (dx, dy))


def _landing(setup: GeneratorSetup, attempt: Attempt, key: int) -> Step | None:
    """The step of ``key`` in the timeline of ``attempt``, or None."""
    references = attempt.state.references
    items = () if references is None else references.items
    for item in items:
        if isinstance(item, Step) and setup.key(item.t_begin) == key:
            return item
    return None


def adjusted_message(
    setup: GeneratorSetup, first: Attempt, last: Attempt, shifts: list[LandingShift], generated: int
) -> str:
    """What the adjustment of one cycle took: for each step moved (by 0.05 mm or more), its
    landing before and after (the landing region and the free-leg limits may take less than
    was asked), the landings tried and the generations again."""
    size = shifts[0].error  # the error of the cycle as first generated
    parts = []
    for key in dict.fromkeys(setup.key(s.t_begin) for s in shifts):
        before, after = _landing(setup, first, key), _landing(setup, last, key)
        if before is None or after is None:
            continue
        dx, dy = after.target.x - before.target.x, after.target.y - before.target.y
        if math.hypot(dx, dy) < 5e-5:  # held where it was (by the limits): not a move
            continue
        parts.append(
            f"{after.swing_side.value} landing moved by ({1e3 * dx:.1f}, {1e3 * dy:.1f}) mm "
            f"to ({after.target.x:.3f}, {after.target.y:.3f})"
        )
    held = "no landing could move" + (", generated again on this cycle's model error" if generated else "")
    taken = "; ".join(parts) if parts else held  # (retry_state gives a try the attempt's own)
    tries = f"{len(shifts)} {'try' if len(shifts) == 1 else 'tries'}, {generated} generated"
    return f"ZMP error {1e3 * size:.1f} mm: {taken} ({tries})"
