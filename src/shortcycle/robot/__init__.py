"""Robot model layer: description (names, geometry), pinocchio model, leg IK, multibody ZMP."""

from shortcycle.robot.description import JVRC1, RobotDescription

__all__ = ["JVRC1", "RobotDescription"]
