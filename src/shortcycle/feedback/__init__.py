"""Sensor feedback at 1 ms (paper Sec. 5): measured ZMP and torso ZMP tracking, eqs. (13), (15);
and the CoM deviation of a tipping robot from its IMU, for the landing choice."""

from shortcycle.feedback.tilt import predicted_deviation_state, tilt_com_deviation
from shortcycle.feedback.torso import TorsoFeedback
from shortcycle.feedback.zmp import measured_zmp

__all__ = ["TorsoFeedback", "measured_zmp", "predicted_deviation_state", "tilt_com_deviation"]
