"""Sensor feedback at 1 ms (paper Sec. 5): measured ZMP and torso ZMP tracking, eqs. (13), (15)."""

from shortcycle.feedback.torso import TorsoFeedback
from shortcycle.feedback.zmp import measured_zmp

__all__ = ["TorsoFeedback", "measured_zmp"]
