"""One generation from a start state, paper Fig. 3 (a)-(i): :func:`generate`, with its
steps (a) :func:`take` and (b) :func:`plan`, and the segment it emits. Pure functions of
a :class:`GeneratorSetup`, a :class:`GeneratorState` and the :class:`CycleInputs`;
:mod:`.cycle` runs them, again for the foot placement adjustment's tries.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from shortcycle.events import EventKind, GeneratorEvent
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
from shortcycle.preview.controller import PreviewResult
from shortcycle.references.feet import FeetReference, feet_reference, phase_labels

Array = NDArray[np.float64]

#: The sections of Fig. 3 timed by :class:`Stopwatch`.
SECTIONS = ("a", "b", "cd", "e", "f", "g", "h", "i")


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
