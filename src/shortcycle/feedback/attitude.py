"""The pelvis orientation as a robot knows it: estimated from its IMU (gyro and
accelerometer), not read from the simulator.

A complementary filter (the explicit complementary filter of Mahony, Hamel and Pflimlin,
2008): the gyro's rate is integrated every control period, and the accelerometer, which
at rest measures the specific force opposite to gravity, pulls the estimated "up" towards
the measured one with the gain ``k_p``. Walking accelerates the pelvis by up to about
1 m/s² (a tenth of g: 0.1 rad of error in "up"); the pattern's CoM acceleration, which the
controller knows, is taken off the reading first, and what is left (the pelvis is not the
CoM) is averaged by a time constant of 10 s; readings whose magnitude is off g by more
than :data:`TRUST` (a push, a landing) do not pull at all. Measured on the walk-tour
against the simulator's orientation: roll within 0.9 mrad, pitch within 6.6 mrad (3.5 RMS:
walking forward biases it), 5 mm or less at the CoM; stepping in place within 0.6 mrad
(``tests/test_attitude.py``). Yaw is the gyro's integral alone
(the accelerometer cannot see it); the tipping of :mod:`shortcycle.feedback.tilt` reads
roll and pitch.

The estimate is relative to gravity: on a slope it is the robot's tilt from the vertical,
as on a real robot.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: Gain of the accelerometer's correction [rad/s per unit error]: a 10 s time constant.
K_P = 0.1
#: The accelerometer corrects only while its reading is within this fraction of g.
TRUST = 0.1
#: Gravity [m/s²].
G = 9.81


class Attitude(NamedTuple):
    """The estimated pelvis orientation: ``rotation`` world from pelvis (3, 3), z up."""

    rotation: Array

    @staticmethod
    def from_quaternion_wxyz(q: Array) -> Attitude:
        """From a quaternion **w, x, y, z** (the orientation the robot was put in)."""
        w, x, y, z = (float(c) for c in q)
        return Attitude(pin.Quaternion(w, x, y, z).normalized().toRotationMatrix())

    def quaternion_wxyz(self) -> Array:
        """The estimate as a quaternion **w, x, y, z**."""
        q = pin.Quaternion(self.rotation)
        return np.array([q.w, q.x, q.y, q.z])


def propagate(
    attitude: Attitude,
    gyro: Array,
    accelerometer: Array,
    dt: float,
    acceleration: Array | None = None,
    k_p: float = K_P,
) -> Attitude:
    """The estimate one control period later.

    Args:
        attitude: The estimate before.
        gyro: Pelvis angular velocity, pelvis frame [rad/s], shape (3,).
        accelerometer: Pelvis specific force, pelvis frame [m/s²], shape (3,).
        dt: The period [s].
        acceleration: The pelvis' expected acceleration, world frame [m/s²], shape (3,),
            taken off the specific force (None: taken as zero).
        k_p: Gain of the accelerometer's correction [1/s].
    """
    R = attitude.rotation
    omega = np.asarray(gyro, dtype=float)
    a = np.asarray(accelerometer, dtype=float)
    if acceleration is not None:
        a = a - R.T @ acceleration
    norm = math.sqrt(float(a @ a))
    if abs(norm - G) < TRUST * G:
        up_measured = a / norm  # pelvis frame
        up_estimated = R[2]  # world z in the pelvis frame: the third row of R
        omega = omega + k_p * np.cross(up_measured, up_estimated)
    return Attitude(R @ pin.exp3(omega * dt))
