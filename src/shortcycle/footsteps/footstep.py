"""Sides, planar poses and footsteps (landing poses on the floor z = 0)."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass


class Side(enum.Enum):
    """A foot, or the side of the robot."""

    LEFT = "left"
    RIGHT = "right"

    @property
    def other(self) -> Side:
        """The opposite side."""
        return Side.RIGHT if self is Side.LEFT else Side.LEFT

    @property
    def sign(self) -> float:
        """+1 for the left side (positive y of the robot), -1 for the right."""
        return 1.0 if self is Side.LEFT else -1.0


def wrap_angle(angle: float) -> float:
    """Angle wrapped to [-pi, pi) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class Pose2D:
    """Pose of a sole frame on the floor, in the world frame.

    Attributes:
        x: Position along world x [m].
        y: Position along world y [m].
        yaw: Rotation about world z [rad].
    """

    x: float
    y: float
    yaw: float = 0.0

    def compose(self, dx: float, dy: float, dyaw: float = 0.0) -> Pose2D:
        """This pose moved by (dx, dy) in its own frame and turned by dyaw."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose2D(self.x + c * dx - s * dy, self.y + s * dx + c * dy, self.yaw + dyaw)

    def relative_to(self, other: Pose2D) -> tuple[float, float, float]:
        """This pose in the frame of ``other``: (dx [m], dy [m], dyaw [rad], wrapped)."""
        c, s = math.cos(other.yaw), math.sin(other.yaw)
        ex, ey = self.x - other.x, self.y - other.y
        return c * ex + s * ey, -s * ex + c * ey, wrap_angle(self.yaw - other.yaw)

    def midpoint(self, other: Pose2D) -> Pose2D:
        """Pose halfway between this pose and ``other`` (yaw along the shorter arc)."""
        return Pose2D(
            0.5 * (self.x + other.x),
            0.5 * (self.y + other.y),
            self.yaw + 0.5 * wrap_angle(other.yaw - self.yaw),
        )


@dataclass(frozen=True)
class Footstep:
    """One commanded step: which foot lands where, and when.

    Attributes:
        side: The foot that swings and lands.
        pose: Landing pose of its sole frame, world frame [m, m, rad].
        duration: Step duration, from mid double support to mid double support [s].
        double_support: Double-support duration around the landing [s].
    """

    side: Side
    pose: Pose2D
    duration: float
    double_support: float
