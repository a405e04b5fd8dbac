"""What the upper layer has asked for, turned into footsteps for the timeline."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from shortcycle.footsteps.commands import FootstepCommand, StopCommand, VelocityCommand
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.footsteps.step import Step
from shortcycle.footsteps.velocity_planner import first_swing_side, plan_velocity_footstep
from shortcycle.parameters import GaitParameters

#: Feet closer than this to side by side need no closing step [m, rad].
SIDE_BY_SIDE_TOLERANCE = (0.01, 0.02)


@dataclass
class UpperLayer:
    """Walking commands in force: a footstep list, a velocity, or stop.

    Attributes:
        gait: Gait parameters.
        pending: Footsteps not yet begun (footstep-list mode).
        velocity: Walking velocity (velocity mode), or None.
        stopping: A stop was asked for: close the feet, then stand.
        clamped: Whether the velocity planner clamped the footstep of each
            source index last time it was planned.
        fresh: A footstep list arrived and was not yet aligned with the step
            in progress.
    """

    gait: GaitParameters
    pending: list[Footstep] = field(default_factory=list)
    velocity: VelocityCommand | None = None
    stopping: bool = False
    clamped: dict[int, bool] = field(default_factory=dict)
    fresh: bool = False

    def copy(self) -> UpperLayer:
        """An independent copy (the pending list and the clamp flags are copied)."""
        return replace(self, pending=list(self.pending), clamped=dict(self.clamped))

    def accept(self, command: FootstepCommand | VelocityCommand | StopCommand) -> None:
        """Take a validated walking command; it replaces the one in force."""
        if isinstance(command, FootstepCommand):
            self.pending, self.velocity, self.stopping = list(command.footsteps), None, False
            self.fresh = True
        elif isinstance(command, VelocityCommand):
            self.pending, self.velocity, self.stopping = [], command, False
        else:
            self.pending, self.velocity, self.stopping = [], None, True

    def next_footstep(self, taken: int, feet: dict[Side, Pose2D], last_swing: Side | None) -> Footstep | None:
        """Footstep number ``taken`` from now (see :data:`~shortcycle.references.timeline.FootstepSource`)."""
        if self.velocity is not None:
            side = first_swing_side(self.velocity) if last_swing is None else last_swing.other
            footstep, clamped = plan_velocity_footstep(feet[side.other], side, self.velocity, self.gait)
            self.clamped[taken] = clamped
            return footstep
        if taken < len(self.pending):
            return self.pending[taken]
        if self.stopping and last_swing is not None and taken == len(self.pending):
            return self.closing_footstep(feet, last_swing)
        return None

    def closing_footstep(self, feet: dict[Side, Pose2D], last_swing: Side) -> Footstep | None:
        """The step that brings the feet side by side, or None if they already are."""
        side = last_swing.other
        support = feet[last_swing]
        goal = support.compose(0.0, side.sign * self.gait.foot_spacing, 0.0)
        dx, dy, dyaw = feet[side].relative_to(goal)
        if math.hypot(dx, dy) < SIDE_BY_SIDE_TOLERANCE[0] and abs(dyaw) < SIDE_BY_SIDE_TOLERANCE[1]:
            return None
        return Footstep(side, goal, self.gait.step_duration, self.gait.double_support_duration)

    def consume(self) -> None:
        """The first footstep has begun: drop it from the list."""
        if self.pending:
            self.pending.pop(0)
        elif self.stopping:
            self.stopping = False  # the closing step is under way; then stand

    def requested_landing(self, step: Step, t_now: float) -> tuple[Pose2D | None, str | None]:
        """The landing the commands ask of the step in progress.

        A footstep list whose first footstep names the foot now swinging
        asks for a new landing of that step (and is consumed); the velocity
        planner asks for one every cycle. After ``te`` the landing is fixed.

        Returns:
            The requested landing (None: no request), and a message if a
            requested landing change came too late.
        """
        fresh, self.fresh = self.fresh, False
        late = t_now >= step.te
        if self.velocity is not None:
            if late:
                return None, None
            footstep, _ = plan_velocity_footstep(step.support, step.swing_side, self.velocity, self.gait)
            return footstep.pose, None
        if fresh and self.pending and self.pending[0].side is step.swing_side:
            footstep = self.pending.pop(0)
            if late:
                return None, (
                    f"landing change of the {step.swing_side.value} foot came after te = {step.te:.2f} s; "
                    "it lands where planned"
                )
            return footstep.pose, None
        return None, None
