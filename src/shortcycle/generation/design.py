"""Steps (a) and (b) of Fig. 3, and what a cycle fixes when it ends: taking the commands,
designing the timeline and the references, committing the items that began.

Pure functions of a :class:`GeneratorSetup` and a :class:`GeneratorState`; what happened
is told through a ``report`` callable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from shortcycle.events import EventKind
from shortcycle.footsteps.commands import Command, PostureCommand
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.footsteps.landings import Report, limit_designed_step, prepare_footstep, report_once, retarget
from shortcycle.footsteps.step import Step
from shortcycle.generation.stage_state import BodyReferences
from shortcycle.generation.state import CycleReferences, GeneratorState
from shortcycle.generation.whole_body_stage import COM_DIFFERENCE_STEP
from shortcycle.references.feet import FeetReference, feet_reference
from shortcycle.references.posture import FIRST_JOINT, TORSO_PITCH, TORSO_ROLL
from shortcycle.references.timeline import Item, design_timeline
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
    return replace(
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
    progress is aimed at the landing they ask for (Sec. 6)."""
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
        new, book = retarget(setup.rules, book, step, requested, t0, report)
        committed = (*committed[:-1], new)
    return replace(state, posture=posture, upper=replace(upper, fresh=False), committed=committed, book=book)


@dataclass(frozen=True)
class Design:
    """Step (b) of one cycle.

    Attributes:
        references: Sample times, timeline, ZMP reference.
        state: The state with the landing book updated by the design.
        notes: Clamp and limit messages per step key, reported when the step begins.
        velocity_clamped: Whether the velocity planner clamped each footstep it gave, in order.
    """

    references: CycleReferences
    state: GeneratorState
    notes: dict[int, str]
    velocity_clamped: tuple[bool, ...]


def design(setup: GeneratorSetup, state: GeneratorState) -> Design:
    """(b) The timeline and the ZMP reference over s + tp1 + tp2 from ``state.t``."""
    p, g = setup.params.preview, setup.params.gait
    t0 = state.t
    t_ref = t0 + setup.t_samples
    book = state.book
    notes: dict[int, str] = {}
    clamped: list[bool] = []

    def source(taken: int, feet: dict[Side, Pose2D], last_swing: Side | None) -> Footstep | None:
        footstep, was_clamped = state.upper.next_footstep(taken, feet, last_swing)
        clamped.append(was_clamped)
        return footstep

    def prepare(footstep: Footstep, t_begin: float, feet: dict[Side, Pose2D]) -> Footstep:
        nonlocal book
        footstep, book, note = prepare_footstep(setup.rules, book, footstep, t_begin, feet)
        if note is not None:
            notes[setup.key(t_begin)] = note
        return footstep

    def finish(step: Step) -> Step:
        step, note = limit_designed_step(setup.rules, step)
        if note is not None:
            key = setup.key(step.t_begin)
            notes[key] = f"{notes[key]}; {note}" if key in notes else note
        return step

    items = design_timeline(
        t_now=t0,
        t_until=t_ref[-1] + p.dt,
        committed=state.committed,
        feet=state.feet,
        source=source,
        start_duration=g.start_duration,
        stop_duration=g.stop_duration,
        xy_start=g.swing_xy_start,
        xy_end=g.swing_xy_end,
        prepare=prepare,
        finish=finish,
    )
    references = CycleReferences(
        t=t_ref[: setup.n_generate + 1].copy(), items=items, zmp_ref=zmp_reference(items, t_ref)
    )
    return Design(references, replace(state, book=book), notes, tuple(clamped))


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
    upper, book = state.upper, state.book
    source_index = 0
    for item in new:
        if isinstance(item, Step):
            key = setup.key(item.t_begin)
            note = planned.notes.get(key)
            if note:
                book = report_once(book, key, EventKind.CLAMPED, note, report)
            if upper.velocity is not None and source_index < len(planned.velocity_clamped):
                if planned.velocity_clamped[source_index]:
                    report(
                        EventKind.CLAMPED,
                        f"velocity command clamped to the stride limits for the {item.swing_side.value} step",
                    )
            upper = upper.consume()
            source_index += 1
    return replace(state, committed=(*kept, *new), upper=upper, book=book)


def _is_interruptible(item: Item) -> bool:
    return not isinstance(item, Step) and not item.is_stop


def mean_angle(a: Array, b: Array) -> Array:
    """Angle halfway between ``a`` and ``b`` along the shorter arc [rad]."""
    return np.asarray(a + 0.5 * (np.mod(b - a + math.pi, 2.0 * math.pi) - math.pi))
