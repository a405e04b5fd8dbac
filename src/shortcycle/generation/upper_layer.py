"""What the upper layer has asked for, turned into footsteps for the timeline.

:class:`UpperLayer` is a value: every change returns a new one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from shortcycle.footsteps.commands import FootstepCommand, StopCommand, VelocityCommand
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.footsteps.step import Step
from shortcycle.footsteps.velocity_planner import first_swing_side, plan_velocity_footstep, step_timing
from shortcycle.parameters import GaitParameters

#: Feet closer than this to side by side need no closing step [m, rad].
SIDE_BY_SIDE_TOLERANCE = (0.01, 0.02)


@dataclass(frozen=True)
class UpperLayer:
    """Walking commands in force: a footstep list, a velocity, or stop.

    Attributes:
        gait: Gait parameters.
        pending: Footsteps not yet begun (footstep-list mode).
        velocity: Walking velocity (velocity mode), or None.
        stopping: A stop was asked for: close the feet, then stand.
        fresh: A footstep list arrived and was not yet aligned with the step
            in progress.
        closing_timing: Step duration and double support [s] of the closing step: those
            of the velocity command the stop ended, if it gave them (a walk on 0.25 s steps
            closes on a 0.25 s step, not on the gait's 0.8 s); None: the gait's.
    """

    gait: GaitParameters
    pending: tuple[Footstep, ...] = ()
    velocity: VelocityCommand | None = None
    stopping: bool = False
    fresh: bool = False
    closing_timing: tuple[float, float] | None = None

    def accept(self, command: FootstepCommand | VelocityCommand | StopCommand) -> UpperLayer:
        """A validated walking command replaces the one in force."""
        if isinstance(command, FootstepCommand):
            return replace(self, pending=tuple(command.footsteps), velocity=None, stopping=False, fresh=True)
        if isinstance(command, VelocityCommand):
            return replace(self, pending=(), velocity=command, stopping=False)
        if self.velocity is not None:
            timing: tuple[float, float] | None = step_timing(self.velocity, self.gait)
        else:  # a second stop keeps the first's
            timing = self.closing_timing if self.stopping else None
        return replace(self, pending=(), velocity=None, stopping=True, closing_timing=timing)

    def next_footstep(
        self, taken: int, feet: dict[Side, Pose2D], last_swing: Side | None
    ) -> tuple[Footstep | None, bool]:
        """Footstep number ``taken`` from now (see :data:`~shortcycle.references.timeline.FootstepSource`),
        and whether the velocity planner clamped it to the stride limits."""
        if self.velocity is not None:
            side = first_swing_side(self.velocity) if last_swing is None else last_swing.other
            return plan_velocity_footstep(feet[side.other], side, self.velocity, self.gait)
        if taken < len(self.pending):
            return self.pending[taken], False
        if self.stopping and last_swing is not None and taken == len(self.pending):
            return self.closing_footstep(feet, last_swing), False
        return None, False

    def closing_footstep(self, feet: dict[Side, Pose2D], last_swing: Side) -> Footstep | None:
        """The step that brings the feet side by side, or None if they already are."""
        side = last_swing.other
        support = feet[last_swing]
        goal = support.compose(0.0, side.sign * self.gait.foot_spacing, 0.0)
        dx, dy, dyaw = feet[side].relative_to(goal)
        if math.hypot(dx, dy) < SIDE_BY_SIDE_TOLERANCE[0] and abs(dyaw) < SIDE_BY_SIDE_TOLERANCE[1]:
            return None
        duration, double_support = self.closing_timing or (
            self.gait.step_duration,
            self.gait.double_support_duration,
        )
        return Footstep(side, goal, duration, double_support)

    def stale(self) -> UpperLayer:
        """This upper layer with its footstep list aligned (not fresh any more)."""
        return replace(self, fresh=False) if self.fresh else self

    def consume(self) -> UpperLayer:
        """The first footstep has begun: drop it from the list."""
        if self.pending:
            return replace(self, pending=self.pending[1:])
        if self.stopping:
            return replace(self, stopping=False)  # the closing step is under way; then stand
        return self

    def requested_landing(self, step: Step, t_now: float) -> tuple[UpperLayer, Pose2D | None, str | None]:
        """The landing the commands ask of the step in progress.

        A footstep list whose first footstep names the foot now swinging
        asks for a new landing of that step (and is consumed); the velocity
        planner asks for one every cycle. After ``te`` the landing is fixed.

        Returns:
            The upper layer after the request, the requested landing (None: no
            request), and a message if a requested landing change came too late.
        """
        fresh, upper = self.fresh, self.stale()
        late = t_now >= step.te
        if self.velocity is not None:
            if late:
                return upper, None, None
            footstep, _ = plan_velocity_footstep(step.support, step.swing_side, self.velocity, self.gait)
            return upper, footstep.pose, None
        if fresh and self.pending and self.pending[0].side is step.swing_side:
            footstep, upper = self.pending[0], replace(upper, pending=self.pending[1:])
            if late:
                return (
                    upper,
                    None,
                    f"landing change of the {step.swing_side.value} foot came after te = {step.te:.2f} s; "
                    "it lands where planned",
                )
            return upper, footstep.pose, None
        return upper, None, None
