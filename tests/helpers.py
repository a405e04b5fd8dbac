"""Small builders shared by the tests."""

from __future__ import annotations

from shortcycle.footsteps.commands import FootstepCommand
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.parameters import GaitParameters
from shortcycle.scenarios import straight_footsteps


def forward_command(n: int = 10, length: float = 0.2) -> FootstepCommand:
    """``n`` steps of ``length`` forward, then the closing step."""
    return FootstepCommand(straight_footsteps(n, length, GaitParameters()))


def footsteps_source(steps: list[Footstep]):
    """A footstep source that hands out ``steps`` in order, then nothing."""

    def source(taken, feet, last_swing):
        return steps[taken] if taken < len(steps) else None

    return source


def side_by_side(spacing: float = 0.19) -> dict[Side, Pose2D]:
    """Both soles at x = 0, ``spacing`` apart."""
    return {Side.LEFT: Pose2D(0.0, spacing / 2), Side.RIGHT: Pose2D(0.0, -spacing / 2)}
