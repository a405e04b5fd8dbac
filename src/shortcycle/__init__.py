"""shortcycle: short-cycle walking pattern generation for humanoids.

An implementation of Nishiwaki & Kagami, "Short Cycle Pattern Generation for
Online Walking Control of Humanoids": the walking pattern is regenerated every
20 ms by ZMP preview control from the state the robot is really in.
"""

from shortcycle.exceptions import CommandError, InputError, ScenarioError, ShortcycleError
from shortcycle.footsteps import (
    Footstep,
    FootstepCommand,
    Pose2D,
    PostureCommand,
    Side,
    StopCommand,
    VelocityCommand,
)
from shortcycle.generation import Pattern, PatternGenerator, Segment
from shortcycle.parameters import GaitParameters, Parameters, PreviewParameters

__version__ = "0.1.0"

__all__ = [
    "CommandError",
    "Footstep",
    "FootstepCommand",
    "GaitParameters",
    "InputError",
    "Parameters",
    "Pattern",
    "PatternGenerator",
    "Pose2D",
    "PostureCommand",
    "PreviewParameters",
    "ScenarioError",
    "Segment",
    "ShortcycleError",
    "Side",
    "StopCommand",
    "VelocityCommand",
    "__version__",
]
