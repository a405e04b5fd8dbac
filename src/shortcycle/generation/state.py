"""The generator's state and the inputs of one cycle: values that can be copied, pickled
and sent to another process.

One cycle is ``(GeneratorState, CycleInputs) -> (Segment, GeneratorState)``
(:func:`shortcycle.generation.cycle.cycle`); nothing of a state changes after it is made,
so an attempt that is discarded leaves no trace.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from shortcycle.events import GeneratorEvent
from shortcycle.footsteps.commands import Command
from shortcycle.footsteps.footstep import Pose2D, Side
from shortcycle.footsteps.landing_book import LandingBook
from shortcycle.generation.segment import CoMState
from shortcycle.generation.stage_state import StageState
from shortcycle.generation.upper_layer import UpperLayer
from shortcycle.generation.values import Refrozen
from shortcycle.references.posture import PostureReference
from shortcycle.references.timeline import Item

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class CycleReferences(Refrozen):
    """References designed in step (b) of one cycle.

    Attributes:
        t: Sample times of the generated interval s + tp2 [s], shape (K + 1,).
        items: The timeline.
        zmp_ref: ZMP reference over s + tp1 + tp2 [m], shape (K + N, 2).
        notes: Clamp and limit messages of the designed steps, (step key, message) pairs,
            reported when the step begins (by the cycle that commits it, or by a continuation).
        velocity_clamped: Keys of the designed steps whose footstep the velocity planner
            clamped to the stride limits (reported when the step begins).
    """

    t: Array
    items: tuple[Item, ...]
    zmp_ref: Array
    notes: tuple[tuple[int, str], ...] = ()
    velocity_clamped: frozenset[int] = frozenset()

    def note(self, key: int) -> str | None:
        """The note on the designed step of key ``key``, or None."""
        return next((text for k, text in self.notes if k == key), None)


@dataclass(frozen=True, eq=False)
class GeneratorState:
    """Everything one cycle hands to the next.

    Attributes:
        t: Start time of the next cycle, the connection time [s].
        cycles: Cycles generated so far.
        committed: Timeline items that have begun (their timing is fixed), in order.
        left, right: Sole poses before the first committed item, world frame.
        com: Cart-table CoM state at ``t`` (and the jerk of the sample before).
        com_height: CoM height zh of the last cycle [m].
        posture: Torso orientation and upper-body references.
        upper: Walking commands in force.
        book: Commanded landings, adjustment offsets and notes per step.
        stage: The whole-body stage's state, or None without the whole-body model.
        references: The last cycle's references (continuation needs them), or None.
        events: What the cycle that produced this state reported, in order (the
            generator's log keeps them all; the state stays the same size however long
            the walk).
        leg_clamped: The last cycle clamped a leg pose (a clamp is reported when it begins).
        zmp_error: The worst ZMP error the foot placement adjustment checked in the last
            cycle [m] (0 without the whole-body model).
        quick_until: The steps that begin before this time [s] are taken on the quick
            timing of the step timing adjustment (:mod:`shortcycle.generation.step_timing`).
    """

    t: float
    cycles: int
    committed: tuple[Item, ...]
    left: Pose2D
    right: Pose2D
    com: CoMState
    com_height: float
    posture: PostureReference
    upper: UpperLayer
    book: LandingBook
    stage: StageState | None
    references: CycleReferences | None
    events: tuple[GeneratorEvent, ...] = ()
    leg_clamped: bool = False
    zmp_error: float = 0.0
    quick_until: float = -math.inf

    @property
    def feet(self) -> dict[Side, Pose2D]:
        """Sole poses before the first committed item, by side (a new dict)."""
        return {Side.LEFT: self.left, Side.RIGHT: self.right}


@dataclass(frozen=True, eq=False)
class CycleInputs:
    """What enters one cycle from outside.

    Attributes:
        commands: Validated commands sent since the last cycle, in order.
        com_deviation: Measured CoM deviation from the plan predicted at the connection,
            [position m; velocity m/s; acceleration m/s²] x (x, y), world frame, or None:
            the tipping the closed loop measured (:mod:`shortcycle.feedback.tilt`), used by
            the foot placement adjustment and the step timing adjustment's trigger only.
        deadline: Monotonic time (``time.monotonic()``, the same clock in every process of
            the machine) [s] by which the cycle should be done, or None (no deadline: the
            lock-step loop, plans, benchmarks). The foot placement adjustment starts no
            tries and no generation again that a generation as long as the longest so far
            would carry past it (:func:`~shortcycle.generation.cycle.adjust`): in real time a
            cycle with fewer tries beats a late one, which the continuation replaces (a
            ``tries-cut`` event).
    """

    commands: tuple[Command, ...] = ()
    com_deviation: Array | None = None
    deadline: float | None = None


def main_reference(zmp_ref: Array, state: GeneratorState) -> Array:
    """The main pass's ZMP reference: the target less the last cycle's model error."""
    if state.stage is None or state.stage.model_error is None:
        return zmp_ref
    d = state.stage.model_error
    reference = zmp_ref.copy()
    reference[: d.shape[0]] -= d
    return reference
