"""Footsteps: poses, upper-layer commands, the velocity planner and the step timeline."""

from shortcycle.footsteps.commands import (
    Command,
    FootstepCommand,
    PostureCommand,
    StopCommand,
    VelocityCommand,
)
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.footsteps.step import Step

__all__ = [
    "Command",
    "Footstep",
    "FootstepCommand",
    "Pose2D",
    "PostureCommand",
    "Side",
    "Step",
    "StopCommand",
    "VelocityCommand",
]
