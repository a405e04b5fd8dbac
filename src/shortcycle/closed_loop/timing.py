"""Sec. 5 of the paper: when a new pattern takes over, and where it starts.

At ``ts`` the pattern generated one cycle earlier takes over and absorbs its share
of the feedback correction; the generation for ``tu = ts + s`` starts from the
generator's own state at ``tu`` plus the correction predicted there by eq. (15).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from shortcycle.feedback.attitude import Attitude
from shortcycle.feedback.tilt import predicted_deviation_state, tilt_com_deviation
from shortcycle.feedback.torso import TorsoFeedback

Array = NDArray[np.float64]

#: The ways of eq. (15): 1, the correction's velocity taken as zero (the paper's choice),
#: or 2, the correction keeps the velocity it had over the last cycle.
METHODS = (1, 2)


@dataclass(frozen=True)
class Prediction:
    """The torso correction predicted at ``tu`` (eq. 15), world frame.

    Attributes:
        offset: ΔXh(tu) [m], shape (2,).
        velocity: Its velocity [m/s], shape (2,), with method 2; None with method 1.
    """

    offset: Array
    velocity: Array | None


def connect(
    feedback: TorsoFeedback, absorbed: Array, start_of_cycle: Array, method: int, cycle: float
) -> Prediction:
    """At ``ts``: the pattern that absorbed ``absorbed`` [m] takes over (the correction is
    rebased), and the correction at ``tu = ts + cycle`` [s] is predicted by eq. (15).

    Args:
        feedback: The torso feedback of eq. (13); rebased in place.
        absorbed: Correction the pattern taking over was generated with [m].
        start_of_cycle: The correction at the last ``ts``, before the rebase [m].
        method: 1 or 2, see :data:`METHODS`.
        cycle: The cycle s [s].
    """
    rate = (feedback.correction - start_of_cycle) / cycle  # ΔẊh over the last cycle
    feedback.rebase(absorbed)
    predicted = feedback.predicted()
    if method == 2:
        return Prediction(predicted + rate * cycle, rate)
    return Prediction(predicted, None)


def measured_deviation(
    attitude: Attitude, gyro: Array, planned_rpy: Array, com_height: float, cycle: float
) -> Array:
    """The CoM deviation of the robot tipping about a sole edge, from the pelvis IMU at ``ts``
    (the orientation estimated from it, :mod:`shortcycle.feedback.attitude`, and the gyro
    [rad/s], pelvis frame), carried to ``tu`` as eq. (15) does: [position m; velocity m/s;
    acceleration m/s²] x (x, y), world frame (:mod:`shortcycle.feedback.tilt`)."""
    displacement, velocity = tilt_com_deviation(attitude.quaternion_wxyz(), planned_rpy, gyro, com_height)
    return np.asarray(predicted_deviation_state(displacement, velocity, cycle))
