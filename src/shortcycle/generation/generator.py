"""The short-cycle pattern generator: one call of :meth:`PatternGenerator.cycle` is
one 20 ms regeneration (paper Sec. 4.1, Fig. 3).

Built once (gain table, preview response matrices, robot), then updated
cheaply every cycle. Each cycle:

(a) takes the commands submitted since the last cycle;
(b) designs the timeline and the references over s + tp1 + tp2;
(c)(d) takes the CoM start state at the connection time t0 (the previous
    pattern's state, or the robot's posture at rest when motion starts);
(e) runs preview control for s + tp2 = 0.72 s;
(f)-(i) hands the result to the whole-body correction stage when a robot
    model is attached (see :class:`Correction`);
and returns the next 20 ms as an immutable :class:`Segment`.
"""

from __future__ import annotations

import copy
import logging
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from shortcycle.exceptions import CommandError
from shortcycle.footsteps.commands import (
    FootstepCommand,
    PostureCommand,
    StopCommand,
    VelocityCommand,
    validate_command,
)
from shortcycle.footsteps.footstep import Pose2D, Side
from shortcycle.footsteps.step import Step
from shortcycle.generation.segment import CoMState, Segment
from shortcycle.generation.upper_layer import UpperLayer
from shortcycle.parameters import Parameters
from shortcycle.preview.controller import PreviewController, PreviewResult
from shortcycle.preview.table import GainTable, load_gain_table
from shortcycle.references.feet import feet_reference, phase_labels
from shortcycle.references.posture import FIRST_JOINT, TORSO_PITCH, TORSO_ROLL, PostureReference
from shortcycle.references.timeline import Item, design_timeline
from shortcycle.references.zmp import zmp_reference
from shortcycle.robot.description import JVRC1, RobotDescription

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


class Correction(Protocol):
    """Steps (f)-(i) of Fig. 3: whole-body check and correction of the main pass."""

    def correct(self, references: CycleReferences, main: PreviewResult) -> None: ...


class PatternGenerator:
    """Regenerates the walking pattern every cycle from the current commands.

    Args:
        params: Generator parameters.
        robot: Robot description (names, geometry).
        table: Preview gain table; loaded from the cache (built if missing) by default.
        feet: Initial sole poses, world frame; default side by side around the origin.
    """

    def __init__(
        self,
        params: Parameters | None = None,
        robot: RobotDescription = JVRC1,
        table: GainTable | None = None,
        feet: dict[Side, Pose2D] | None = None,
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
        self._incoming: list[FootstepCommand | VelocityCommand | StopCommand | PostureCommand] = []
        self.events: list[GeneratorEvent] = []
        self.last_references: CycleReferences | None = None
        self.last_main: PreviewResult | None = None
        self._t_samples: Array = np.asarray(p.dt * np.arange(self.main.n_reference), dtype=np.float64)

    def fork(self) -> PatternGenerator:
        """An independent copy for what-if planning; shares the immutable parts
        (gain table, robot description, preview response matrices)."""
        shared = (self.table, self.robot, self._upper_limits, self.main, self.params)
        return copy.deepcopy(self, memo={id(x): x for x in shared})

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
        """Generate the next cycle's segment and advance by one cycle."""
        p, g = self.params.preview, self.params.gait
        t0 = self.t
        # (a) commands
        self._retire(t0)
        self._take_commands(t0)
        # (b) references
        references = self._design(t0)
        # (c)(d) start state, (e) preview control
        main = self.main.run(self.com_height, self.com_state.q, self.com_state.u_prev, references.zmp_ref)
        self.last_references, self.last_main = references, main
        segment = self._segment(t0, references, main)
        n = self.n_segment
        self.com_state = CoMState(q=main.q[n].copy(), u_prev=main.u[n - 1].copy())
        self._commit(references.items, t0 + g.cycle - 0.5 * p.dt)
        self.t = round((t0 + g.cycle) / p.dt) * p.dt
        self.cycles += 1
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
            new, late = self.upper.align_with_step(step, t0)
            if late:
                self._report("late-landing-change", late)
            self.committed = (*self.committed[:-1], new)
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
        )
        return CycleReferences(
            t=t_ref[: self.n_generate + 1], items=items, zmp_ref=zmp_reference(items, t_ref)
        )

    def _commit(self, items: tuple[Item, ...], t_limit: float) -> None:
        """Items that begin inside the emitted segment are fixed from now on."""
        kept = tuple(item for item in self.committed if not _is_interruptible(item))
        new = [item for item in items[len(kept) :] if item.t_begin < t_limit]
        source_index = 0
        for item in new:
            if isinstance(item, Step):
                if self.upper.velocity is not None and self.upper.clamped.get(source_index, False):
                    self._report(
                        "clamped",
                        f"velocity command clamped to the stride limits for the {item.swing_side.value} step",
                    )
                self.upper.consume()
                source_index += 1
        self.committed = (*kept, *new)

    def _segment(self, t0: float, references: CycleReferences, main: PreviewResult) -> Segment:
        n = self.n_segment
        t = references.t[:n]
        feet = feet_reference(references.items, self.feet, t, self.params.gait.step_height)
        posture = self.posture.value(t)
        yaw = _mean_angle(feet.pose[:, 0, 3], feet.pose[:, 1, 3])
        com = np.column_stack([main.q[:n, 0, :], np.full(n, self.com_height)])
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
            torso_rpy=np.column_stack([posture[:, TORSO_ROLL], posture[:, TORSO_PITCH], yaw]),
            upper_joints=posture[:, FIRST_JOINT:].copy(),
            jerk=main.u[:n].copy(),
        )


def _is_interruptible(item: Item) -> bool:
    return not isinstance(item, Step) and not item.is_stop


def _mean_angle(a: Array, b: Array) -> Array:
    """Angle halfway between ``a`` and ``b`` along the shorter arc [rad]."""
    return a + 0.5 * (np.mod(b - a + math.pi, 2.0 * math.pi) - math.pi)
