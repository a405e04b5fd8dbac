"""Robot model layer: description (names, geometry), pinocchio model, leg IK, multibody ZMP."""

from shortcycle.robot.description import RobotDescription
from shortcycle.robot.robot_file import JVRC1

__all__ = ["JVRC1", "RobotDescription"]
