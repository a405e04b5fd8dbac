"""The short-cycle pattern generator: one call of :meth:`PatternGenerator.cycle` is one
20 ms regeneration (paper Sec. 4.1, Fig. 3).

:class:`PatternGenerator` is the friendly face of a pure core: it holds a
:class:`GeneratorSetup` (built once: gain table, preview response matrices, robot) and
the current :class:`GeneratorState` (a value), and each call replaces the state by the
one :func:`shortcycle.generation.cycle.cycle` returns. The state can be read, pickled,
sent to another process and put back (:attr:`PatternGenerator.state`).

Without a whole-body model (``whole_body=False``) steps (c)(d) take the previous
cart-table state and (f)-(i) are skipped: the pattern of the cart-table model alone.
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from shortcycle.events import EventKind, GeneratorEvent
from shortcycle.exceptions import CommandError, InputError
from shortcycle.footsteps.commands import Command, PostureCommand, validate_command
from shortcycle.footsteps.footstep import Pose2D, Side
from shortcycle.footsteps.step import Step
from shortcycle.generation import continuation as continued
from shortcycle.generation import cycle as core
from shortcycle.generation.segment import Segment
from shortcycle.generation.setup import GeneratorSetup, build_setup, first_state
from shortcycle.generation.state import CycleInputs, CycleReferences, GeneratorState
from shortcycle.generation.upper_layer import UpperLayer
from shortcycle.parameters import Parameters
from shortcycle.preview.table import GainTable, load_gain_table
from shortcycle.references.timeline import Item
from shortcycle.robot.description import RobotDescription
from shortcycle.robot.model import RobotModel
from shortcycle.robot.robot_file import JVRC1
from shortcycle.robot.whole_body import WholeBody

Array = NDArray[np.float64]
log = logging.getLogger("shortcycle")


class PatternGenerator:
    """Regenerates the walking pattern every cycle from the current commands.

    Args:
        params: Generator parameters.
        robot: Robot description (names, geometry).
        table: Preview gain table; loaded from the cache (built if missing) by default. It
            must be the table of ``params.preview`` (its period, gravity, weights and grid of
            CoM heights; :class:`~shortcycle.exceptions.InputError` otherwise).
        feet: Initial sole poses, world frame; default side by side around the origin.
        whole_body: Check and correct the pattern with the multibody model (Fig. 3 c-i).
        correction: Apply the correction (g)-(h); when False the multibody ZMP of
            the uncorrected pattern is still computed and reported.
        start_method: Start state (c)(d): "central" (default) or "paper" (eqs. 10, 11 as
            written), see :mod:`shortcycle.generation.whole_body_stage`.
    """

    def __init__(
        self,
        params: Parameters | None = None,
        robot: RobotDescription = JVRC1,
        table: GainTable | None = None,
        feet: dict[Side, Pose2D] | None = None,
        whole_body: bool = True,
        correction: bool = True,
        start_method: str = "central",
    ) -> None:
        params = params or robot.parameters()
        setup = build_setup(
            params, robot, table or load_gain_table(params.preview), whole_body, correction, start_method
        )
        half = 0.5 * params.gait.foot_spacing
        feet = dict(feet or {Side.LEFT: Pose2D(0.0, half), Side.RIGHT: Pose2D(0.0, -half)})
        self._attach(setup, first_state(setup, feet))

    def _attach(self, setup: GeneratorSetup, state: GeneratorState) -> None:
        self.setup = setup
        self._state = state
        self._queue: list[Command] = []
        self._log: list[GeneratorEvent] = list(state.events)
        #: Wall time of the sections of the last cycle, summed over its attempts [ms].
        self.timings: dict[str, float] = {}
        #: Generations the last cycle ran and kept (1 + the adjustment's generations again).
        self.attempts = 0
        #: The last cycle's wall time split by its generations, each with the adjustment's
        #: tries that led to it [ms] (``CycleResult.tries_ms``).
        self.tries_ms: tuple[float, ...] = ()

    @classmethod
    def restored(cls, setup: GeneratorSetup, state: GeneratorState) -> PatternGenerator:
        """A generator on an existing setup, continuing from ``state``."""
        gen = cls.__new__(cls)
        gen._attach(setup, state)
        return gen

    # -- the state ------------------------------------------------------------------------------

    @property
    def state(self) -> GeneratorState:
        """The current state (a value: pickle it, send it, put it back)."""
        return self._state

    @state.setter
    def state(self, state: GeneratorState) -> None:
        if not isinstance(state, GeneratorState):
            raise InputError("state", f"must be a GeneratorState, got {type(state).__name__}")
        if (state.stage is None) != (self.setup.stage is None):
            raise InputError("state", "comes from a generator with a different whole_body setting")
        self._state = state

    @property
    def params(self) -> Parameters:
        return self.setup.params

    @property
    def robot(self) -> RobotDescription:
        return self.setup.robot

    @property
    def table(self) -> GainTable:
        return self.setup.table

    @property
    def robot_model(self) -> RobotModel:
        """The pinocchio model (whole-body generators only)."""
        if self.setup.model is None:
            raise InputError("whole_body", "this generator has no whole-body model")
        return self.setup.model

    @property
    def body(self) -> WholeBody | None:
        """Kinematics and dynamics of the robot, or None without the whole-body model."""
        return None if self.setup.stage is None else self.setup.stage.body

    @property
    def t(self) -> float:
        """Start time of the next cycle [s]."""
        return self._state.t

    @property
    def cycles(self) -> int:
        return self._state.cycles

    @property
    def committed(self) -> tuple[Item, ...]:
        """Timeline items that have begun."""
        return self._state.committed

    @property
    def feet(self) -> dict[Side, Pose2D]:
        """Sole poses before the first committed item, world frame."""
        return self._state.feet

    @property
    def com_height(self) -> float:
        """CoM height zh of the last cycle [m]."""
        return self._state.com_height

    @property
    def events(self) -> tuple[GeneratorEvent, ...]:
        """Everything this generator object reported so far, in order (the log belongs to the
        object: a state set or restored brings only its own cycle's events)."""
        return tuple(self._log)

    @property
    def last_references(self) -> CycleReferences | None:
        return self._state.references

    @property
    def last_configuration(self) -> Array | None:
        """Configuration of the last emitted sample (pinocchio order, quaternion x, y, z, w),
        or None without the whole-body model."""
        stage = self._state.stage
        return None if stage is None else stage.q_previous

    @property
    def upper(self) -> UpperLayer:
        """The walking commands in force."""
        return self._state.upper

    def commanded_landing(self, step: Step) -> Pose2D:
        """The landing the upper layer commanded for ``step`` (before adjustment and limits)."""
        return self._state.book.commanded_landing(self.setup.key(step.t_begin)) or step.target

    def fork(self) -> PatternGenerator:
        """An independent generator for what-if planning, from the same state (the setup is shared)."""
        gen = PatternGenerator.restored(self.setup, self._state)
        gen._queue = list(self._queue)
        gen._log = list(self._log)
        return gen

    # -- commands and feedback ------------------------------------------------------------------

    def submit(self, command: object) -> None:
        """Queue a command for the next cycle after validating it (a posture command's joints
        are copied: the caller's dict may change afterwards without effect; the other
        commands are immutable).

        Raises:
            CommandError: The command is malformed; it is refused, reported
                in :attr:`events`, and the last good command stays in force.
        """
        try:
            validate_command(command, self.setup.robot.upper_body_limits, self.setup.params.gait)
        except CommandError as exc:
            self._report(EventKind.REFUSED, str(exc))
            raise
        if isinstance(command, PostureCommand):  # the one command with a mutable part
            command = replace(command, joints=dict(command.joints))
        self._queue.append(command)  # type: ignore[arg-type]

    def apply_torso_correction(self, delta_xy: Array, velocity_xy: Array | None = None) -> None:
        """Shift the start of the next cycle by the sensor-feedback torso correction
        predicted at the connection time [m] (eq. 15; method 1: position only, method 2:
        also its velocity [m/s]), world frame, each shape (2,).

        The next cycle then starts from the state the feedback produced (Sec. 5).

        Raises:
            InputError: Not two finite numbers each, or no whole-body model.
        """
        self._state = continued.shift_torso(self.setup, self._state, delta_xy, velocity_xy)

    # -- the cycle ------------------------------------------------------------------------------

    def cycle(self, com_deviation: Array | None = None) -> Segment:
        """Generate the next cycle's segment and advance by one cycle.

        Args:
            com_deviation: Measured CoM deviation from the plan at the connection,
                [position m; velocity m/s; acceleration m/s²] x (x, y), world frame, shape
                (3, 2), for the foot placement and step timing adjustments only (see
                :class:`CycleInputs`).

        Raises:
            InputError: ``com_deviation`` has not the shape (3, 2).
            GenerationError: The generation failed (any other exception is a bug, raised
                as it is); the failure is reported in :attr:`events`, the generator is
                otherwise as before the call and the queued commands wait for the next cycle.
        """
        inputs = self.inputs(com_deviation)
        try:
            result = core.cycle(self.setup, self._state, inputs)
        except Exception as exc:  # reported, then raised again: the caller decides what follows
            self.report_failure(exc)
            raise
        return self.accept(result, inputs)

    def inputs(self, com_deviation: Array | None = None) -> CycleInputs:
        """The inputs of the next cycle: the commands queued so far and ``com_deviation``
        (see :meth:`cycle`). The commands stay queued until a result computed with them is
        accepted (:meth:`accept`), so a generation that is dropped loses none.

        Raises:
            InputError: ``com_deviation`` has not the shape (3, 2).
        """
        if com_deviation is not None:
            com_deviation = np.asarray(com_deviation, dtype=float)
            if com_deviation.shape != (3, 2):
                raise InputError("com_deviation", f"must have shape (3, 2), got {com_deviation.shape}")
        return CycleInputs(tuple(self._queue), com_deviation)

    def accept(self, result: core.CycleResult, inputs: CycleInputs) -> Segment:
        """Take a cycle computed elsewhere (another thread or process) by
        :func:`shortcycle.generation.cycle.cycle` from :attr:`state` and ``inputs`` (made by
        :meth:`inputs`): its commands leave the queue, its state becomes the state.

        Raises:
            InputError: ``result`` is not the cycle after the current state.
        """
        if result.state.cycles != self._state.cycles + 1:
            raise InputError(
                "result", f"is cycle {result.state.cycles}, not the next one ({self._state.cycles + 1})"
            )
        del self._queue[: len(inputs.commands)]
        self._advance(result.state)
        self.timings, self.attempts = result.laps, result.attempts
        self.tries_ms = result.tries_ms
        return result.segment

    def report_failure(self, exc: BaseException | str) -> None:
        """Report a generation that raised ``exc`` in :attr:`events` (or, from a worker that
        generated beside, ``exc`` as "ExceptionType: message")."""
        self._report(EventKind.FAILED, exc if isinstance(exc, str) else f"{type(exc).__name__}: {exc}")

    def continuation(self) -> Segment:
        """The next cycle from the previous cycle's plan, for when a generation fails or is
        late (see :func:`shortcycle.generation.continuation.continuation`); advances by one cycle
        like :meth:`cycle`; the queued commands wait for the next cycle."""
        return self.accept_continuation(*continued.continuation(self.setup, self._state))

    def accept_continuation(self, segment: Segment, state: GeneratorState) -> Segment:
        """Take the continuation ``(segment, state)`` that
        :func:`shortcycle.generation.continuation.continuation` computed from :attr:`state`
        (beforehand, for when the generation is late); the queued commands wait.

        Raises:
            InputError: ``state`` is not the cycle after the current state.
        """
        if state.cycles != self._state.cycles + 1:
            raise InputError("state", f"is cycle {state.cycles}, not the next one ({self._state.cycles + 1})")
        self._advance(state)
        return segment

    def _report(self, kind: EventKind, message: str) -> None:
        self._record(GeneratorEvent(self._state.t, kind, message))

    def _record(self, event: GeneratorEvent) -> None:
        log.warning("t = %.2f s: %s: %s", event.t, event.kind.value, event.message)
        self._log.append(event)

    def _advance(self, state: GeneratorState) -> None:
        """Take ``state``, the next one, and log the events of its cycle."""
        for event in state.events:
            self._record(event)
        self._state = state
