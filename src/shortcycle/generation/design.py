"""Steps (a) and (b) of Fig. 3, and what a cycle fixes when it ends: taking the commands,
designing the timeline and the references, committing the items that began.

Pure functions of a :class:`GeneratorSetup` and a :class:`GeneratorState`; what happened
is told through a ``report`` callable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from shortcycle.events import EventKind
from shortcycle.footsteps.commands import Command, PostureCommand
from shortcycle.footsteps.footstep import Pose2D, Side
from shortcycle.footsteps.landing_book import LandingBook
from shortcycle.footsteps.landings import Report, plan_footstep, report_once, retarget
from shortcycle.footsteps.memo import Lookahead, PlannedStep
from shortcycle.footsteps.shaping import landing_reach, towards
from shortcycle.footsteps.step import Step
from shortcycle.footsteps.velocity_planner import plan_velocity_footstep
from shortcycle.generation.stage_state import BodyReferences
from shortcycle.generation.state import CycleReferences, GeneratorState
from shortcycle.generation.step_timing import quick_footstep
from shortcycle.generation.whole_body_stage import COM_DIFFERENCE_STEP, LOOK_AHEAD
from shortcycle.references.feet import FeetReference, feet_reference
from shortcycle.references.posture import FIRST_JOINT, TORSO_PITCH, TORSO_ROLL
from shortcycle.references.timeline import MAX_ITEMS, Item, Resume, resume, walk_end
from shortcycle.references.zmp import zmp_reference

if TYPE_CHECKING:  # the setup module builds the first state with this one
    from shortcycle.generation.setup import GeneratorSetup

Array = NDArray[np.float64]


def retire(setup: GeneratorSetup, state: GeneratorState, t0: float) -> GeneratorState:
    """Drop the items that ended before ``t0`` [s]; landed feet take their targets; the
    landing book forgets the steps that ended.

    A last step that ends just at ``t0`` stays: the walk goes on from its double support,
    so the next step must not start a walk (with its long first double support)."""
    eps = 1e-9
    keep: list[Item] = []
    feet = state.feet
    last = state.committed[-1] if state.committed else None
    for item in state.committed:
        goes_on = item is last and isinstance(item, Step) and item.t_end > t0 - eps
        if item.t_end <= t0 + eps and not goes_on:
            if isinstance(item, Step):
                feet[item.swing_side] = item.target
        else:
            keep.append(item)
    first = setup.key(keep[0].t_begin if keep else t0)
    return evolve(
        state,
        committed=tuple(keep),
        left=feet[Side.LEFT],
        right=feet[Side.RIGHT],
        book=state.book.pruned(first),
    )


def take_commands(
    setup: GeneratorSetup, state: GeneratorState, commands: tuple[Command, ...], report: Report
) -> GeneratorState:
    """(a) The commands sent since the last cycle take effect at ``state.t``; the step in
    progress is aimed at the landing they ask for (Sec. 6), by an eased velocity command as
    far as the ZMP tolerance allows (:mod:`~shortcycle.footsteps.shaping`)."""
    t0 = state.t
    posture, upper = state.posture, state.upper
    for command in commands:
        if isinstance(command, PostureCommand):
            targets: dict[int, float] = {}
            if command.torso_roll is not None:
                targets[TORSO_ROLL] = float(command.torso_roll)
            if command.torso_pitch is not None:
                targets[TORSO_PITCH] = float(command.torso_pitch)
            for name, value in command.joints.items():
                targets[FIRST_JOINT + setup.upper_index[name]] = float(value)
            posture = posture.retarget(t0, targets, setup.params.gait.posture_transition)
        else:
            upper = upper.accept(command)
    committed, book = state.committed, state.book
    if committed and isinstance(committed[-1], Step) and t0 < committed[-1].t_end - 1e-9:
        step = committed[-1]
        upper, requested, late = upper.requested_landing(step, t0)
        if late:
            report(EventKind.LATE_LANDING_CHANGE, late)
        if requested is not None and upper.velocity is not None and upper.velocity.eased:
            requested = _eased(setup, state, book, step, requested)
        new, book = retarget(setup.rules, book, step, requested, t0, report)
        committed = (*committed[:-1], new)
    return evolve(state, posture=posture, upper=upper.stale(), committed=committed, book=book)


def _eased(
    setup: GeneratorSetup, state: GeneratorState, book: LandingBook, step: Step, requested: Pose2D
) -> Pose2D:
    """The landing of the step in the air for a velocity command: the change the new velocity
    asks for (the planner's landing now minus its landing at the last cycle's velocity)
    added to the landing commanded so far, as far as the ZMP tolerance allows this cycle."""
    commanded = book.commanded_landing(setup.key(step.t_begin)) or step.target
    old = state.upper.velocity
    if old is None:
        wanted = requested
    else:
        before = plan_velocity_footstep(step.support, step.swing_side, old, setup.params.gait)[0].pose
        wanted = Pose2D(
            commanded.x + requested.x - before.x,
            commanded.y + requested.y - before.y,
            commanded.yaw + requested.yaw - before.yaw,
        )
    peak = touchdown_response(setup, state.com_height, step.t_land - state.t)
    reach = landing_reach(peak, setup.params.landing.zmp_tolerance, state.zmp_error)
    return towards(commanded, wanted, reach)


def touchdown_response(setup: GeneratorSetup, zh: float, lead: float) -> float:
    """The largest change of the ZMP error [m] over the samples the adjustment checks when
    the ZMP reference moves by 1 m from a touch-down ``lead`` [s] ahead on (eqs. 16-17 for
    the main pass at CoM height ``zh`` [m]); 0 for a touch-down beyond the preview."""
    m = setup.n_segment + LOOK_AHEAD
    l = max(round(lead / setup.params.preview.dt), 1)
    if l >= setup.main.n_preview + m - 1:
        return 0.0
    return float(np.max(np.abs(setup.main.step_response(zh, l, m))))


@dataclass(frozen=True)
class Design:
    """Step (b) of one cycle.

    Attributes:
        references: Sample times, timeline, ZMP reference, and the notes on its steps.
        state: The state with the landing book updated by the design.
    """

    references: CycleReferences
    state: GeneratorState


def design(setup: GeneratorSetup, state: GeneratorState) -> Design:
    """(b) The timeline and the ZMP reference over s + tp1 + tp2 from ``state.t``.

    The timeline is :func:`~shortcycle.references.timeline.design_timeline` with the upper
    layer's footsteps, prepared and limited by the landing rules
    (:func:`~shortcycle.footsteps.landings.plan_footstep`); the steps after the committed
    items are taken from the :class:`~shortcycle.footsteps.memo.Lookahead` of the commands
    and the feet, designed once as far as a cycle needs them."""
    p = setup.params.preview
    t0 = state.t
    t_ref = t0 + setup.t_samples
    t_until = t_ref[-1] + p.dt
    start = resume(t0, state.committed, state.feet)
    ahead = _lookahead(setup, state, start)
    items = list(start.items)
    commanded: list[tuple[int, Pose2D]] = []
    held: list[tuple[int, tuple[float, float]]] = []
    notes: dict[int, str] = {}
    clamped: set[int] = set()
    t, taken = start.t, 0
    while t < t_until and len(items) < MAX_ITEMS:
        if taken == len(ahead.steps) and ahead.end is None:
            _extend(setup, state, ahead)
        if taken == len(ahead.steps):
            assert ahead.end is not None
            items += ahead.end
            break
        planned = ahead.steps[taken]
        if ahead.clamped[taken]:
            clamped.add(planned.key)
        commanded.append((planned.key, planned.commanded))
        if planned.held is not None:
            held.append((planned.key, planned.held))
        if planned.note is not None:
            notes[planned.key] = planned.note
        items.append(planned.step)
        t = planned.step.t_end
        taken += 1
    book = state.book.with_records(tuple(commanded), tuple(held))
    items_ = tuple(items)
    references = CycleReferences(
        t=t_ref[: setup.n_generate + 1].copy(),
        items=items_,
        zmp_ref=zmp_reference(items_, t_ref),
        notes=tuple(notes.items()),
        velocity_clamped=frozenset(clamped),
    )
    return Design(references, evolve(state, book=book))


def first_step(setup: GeneratorSetup, state: GeneratorState) -> PlannedStep | None:
    """The first step (b) would design after the committed items of ``state``, planned
    alone (it stays in the memo for the design that may follow); None at the walk's end."""
    start = resume(state.t, state.committed, state.feet)
    ahead = _lookahead(setup, state, start)
    if not ahead.steps and ahead.end is None:
        _extend(setup, state, ahead)
    return ahead.steps[0] if ahead.steps else None


def _lookahead(setup: GeneratorSetup, state: GeneratorState, start: Resume) -> Lookahead:
    """The steps after ``start`` for the commands of ``state``, from the memo or new.

    They depend on where they start, on the upper layer's velocity, footsteps, stop, closing
    step's timing and gait (the velocity, footsteps and gait by identity: these are values,
    kept alive in the entry), on the book's adjustments and the commanded landings they were
    held for (re-based on a new command: :meth:`LandingRules.offset_for`) and on the quick
    timing's end (:mod:`.step_timing`)."""
    upper = state.upper
    left, right = start.feet[Side.LEFT], start.feet[Side.RIGHT]
    key = (
        start.t, left.x, left.y, left.yaw, right.x, right.y, right.yaw, start.last_swing, start.walking,
        id(upper.velocity), id(upper.pending), upper.stopping, upper.closing_timing, id(upper.gait),
        state.book.offsets, state.quick_until,
        tuple(state.book.commanded_landing(k) for k, _ in state.book.offsets),  # their commands: rebased
    )  # fmt: skip
    known = setup.rules.memo.lookahead.get(key)
    if known is not None:
        return known
    kept = (upper.velocity, upper.pending, upper.gait)
    ahead = Lookahead([], [], None, start.feet, start.last_swing, start.walking, start.t, kept)
    return setup.rules.memo.lookahead.put(key, ahead)


def _extend(setup: GeneratorSetup, state: GeneratorState, ahead: Lookahead) -> None:
    """One more step for ``ahead``, or its end if the upper layer has no more footsteps."""
    g = setup.params.gait
    footstep, was_clamped = state.upper.next_footstep(len(ahead.steps), ahead.feet, ahead.last_swing)
    if footstep is None:
        ahead.end = walk_end(ahead.t, ahead.feet, ahead.walking, g.stop_duration)
        return
    if ahead.t < state.quick_until - 1e-9:
        footstep = quick_footstep(footstep, setup.params.landing)
    key = setup.key(ahead.t)
    support = ahead.feet[footstep.side.other]
    offset = setup.rules.offset_for(state.book, key, footstep.pose, support, footstep.side)
    planned = plan_footstep(setup.rules, footstep, ahead.t, ahead.feet, ahead.walking, offset, g)
    if planned.held is None and offset != state.book.offset(key):  # re-based for a new command:
        planned = replace(planned, held=offset)  # kept with it (the design records both)
    ahead.steps.append(planned)
    ahead.clamped.append(was_clamped)
    step = planned.step
    ahead.feet = {**ahead.feet, step.swing_side: step.target}
    ahead.last_swing, ahead.walking, ahead.t = step.swing_side, True, step.t_end


def body_references(
    setup: GeneratorSetup, state: GeneratorState, t: Array, items: tuple[Item, ...]
) -> tuple[BodyReferences, FeetReference]:
    """Feet, pelvis orientation and upper body at the sample times ``t``, at t0 +- Δt and at
    tn +- Δt, tn = t0 + s the next connection time (see :class:`BodyReferences`); and the
    feet with their velocities, whose first rows the segment reuses."""
    h, t0 = COM_DIFFERENCE_STEP, state.t
    tn = t0 + setup.params.gait.cycle
    times = np.concatenate([t, [t0 + h, t0 - h, tn + h, tn - h]])
    feet = feet_reference(items, state.feet, times, setup.params.gait.step_height)
    rpy, upper = posture_references(state, times, feet.pose)
    return BodyReferences(feet.pose, rpy, upper, setup.robot.pelvis_height), feet


def posture_references(state: GeneratorState, t: Array, feet: Array) -> tuple[Array, Array]:
    """Pelvis roll, pitch, yaw [rad] (yaw halfway between the feet) and upper-body joints [rad]
    at times ``t``, for soles ``feet`` (x, y, z, yaw) at those times."""
    posture = state.posture.value(t)
    yaw = mean_angle(feet[:, 0, 3], feet[:, 1, 3])
    return np.column_stack([posture[:, TORSO_ROLL], posture[:, TORSO_PITCH], yaw]), posture[:, FIRST_JOINT:]


def commit(
    setup: GeneratorSetup, state: GeneratorState, planned: Design, t_limit: float, report: Report
) -> GeneratorState:
    """The items that begin before ``t_limit`` [s] are fixed from now on; their notes are
    reported, and the footsteps they took leave the upper layer."""
    kept = tuple(item for item in state.committed if not _is_interruptible(item))
    new = [item for item in planned.references.items[len(kept) :] if item.t_begin < t_limit]
    return _commit_items(setup, state, kept, new, planned.references, report)


def commit_continued(
    setup: GeneratorSetup, state: GeneratorState, t_limit: float, report: Report
) -> GeneratorState:
    """:func:`commit` for a cycle that continues the last generated plan (the generation
    failed or was late): the items of that plan (``state.references``) that begin in this
    cycle, from half a sample before its start ``state.t`` to ``t_limit`` [s], are fixed, as
    the cycle would have fixed them; otherwise the next cycle would design anew a step the
    continued pattern has begun to play.

    Every item that begins earlier was fixed by the cycle before, generated or continued:
    both fix up to half a sample before the next start. (By time, not by what is committed:
    a continuation's retire may leave nothing committed, at the end of a stop period, or in
    the gap a landing brought forward leaves before the next step.)"""
    references = state.references
    if references is None:
        return state
    t_from = state.t - 0.5 * setup.params.preview.dt
    new = [item for item in references.items if t_from <= item.t_begin < t_limit]
    return _commit_items(setup, state, state.committed, new, references, report)


def _commit_items(
    setup: GeneratorSetup,
    state: GeneratorState,
    kept: tuple[Item, ...],
    new: list[Item],
    references: CycleReferences,
    report: Report,
) -> GeneratorState:
    """``state`` with ``kept`` then ``new`` committed: the notes of the steps in ``new``
    reported, their footsteps gone from the upper layer."""
    upper, book = state.upper, state.book
    for item in new:
        if isinstance(item, Step):
            key = setup.key(item.t_begin)
            note = references.note(key)
            if note:
                book = report_once(book, key, EventKind.CLAMPED, note, report)
            if upper.velocity is not None and key in references.velocity_clamped:
                report(
                    EventKind.CLAMPED,
                    f"velocity command clamped to the stride limits for the {item.swing_side.value} step",
                )
            upper = upper.consume()
    return evolve(state, committed=(*kept, *new), upper=upper, book=book)


def evolve(state: GeneratorState, **changes: Any) -> GeneratorState:
    """``dataclasses.replace(state, **changes)``. A state has no ``__post_init__``: its fields
    are copied as they are, without the generated ``__init__`` (some µs a call, several calls
    a cycle)."""
    if (
        "__post_init__" in vars(GeneratorState)
        or not changes.keys() <= GeneratorState.__dataclass_fields__.keys()
    ):
        return replace(state, **changes)
    new = object.__new__(GeneratorState)
    new.__dict__.update(state.__dict__)
    new.__dict__.update(changes)
    return new


def _is_interruptible(item: Item) -> bool:
    return not isinstance(item, Step) and not item.is_stop


def mean_angle(a: Array, b: Array) -> Array:
    """Angle halfway between ``a`` and ``b`` along the shorter arc [rad]."""
    return np.asarray(a + 0.5 * (np.mod(b - a + math.pi, 2.0 * math.pi) - math.pi))
