"""The pelvis orientation as a robot knows it: estimated from its IMU (gyro and
accelerometer), not read from the simulator.

A complementary filter (the explicit complementary filter of Mahony, Hamel and Pflimlin,
2008): the gyro's rate is integrated every control period, and the accelerometer, which
at rest measures the specific force opposite to gravity, pulls the estimated "up" towards
the measured one with the gain ``k_p``. Walking accelerates the pelvis by up to about
1 m/s² (a tenth of g: 0.1 rad of error in "up"); the pattern's CoM acceleration, which the
controller knows, is taken off the reading first, and what is left (the pelvis is not the
CoM) is averaged by a time constant of 10 s; readings whose magnitude is off g by more
than :data:`TRUST` (a push, a landing) do not pull at all (a tighter gate biased the
estimate: it dropped the landings' decelerations and kept the rest). Measured on the
walk-tour against the simulator's orientation: roll and pitch within 2.0 mrad (1.6 mm at
the CoM), stepping in place the same (``tests/test_attitude.py``). Yaw is the gyro's integral alone
(the accelerometer cannot see it); the tipping of :mod:`shortcycle.feedback.tilt` reads
roll and pitch.

The estimate is relative to gravity: on a slope it is the robot's tilt from the vertical,
as on a real robot.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from shortcycle.feedback.period import attitude_step

Array = NDArray[np.float64]

#: Gain of the accelerometer's correction [rad/s per unit error]: a 10 s time constant.
K_P = 0.1
#: The estimate starts from the orientation the robot was put in, and for its first
#: ALIGN_TIME [s] (the robot stands before it walks) the gain is K_ALIGN [1/s] (a 0.1 s
#: time constant) and the readings within TRUST_ALIGN of g count (the servos settling
#: shake the pelvis, which the low-pass mostly takes out; the first instant, before the
#: soles touch, is a free fall): it finds its roll and pitch from gravity, a slope's too.
ALIGN_TIME, K_ALIGN, TRUST_ALIGN = 0.7, 10.0, 0.5
#: The accelerometer corrects only while its reading is within this fraction of g
#: (measured, walking forward: 0.1 left a mean pitch error of 2.0 mrad, 0.3 one of 0.4).
TRUST = 0.3
#: Time constant of the accelerometer's low-pass [s]: the landings and the servos shake
#: the pelvis at 50 to 500 Hz, which is not gravity.
TAU_A = 0.02
#: Gravity [m/s²].
G = 9.81


class Attitude(NamedTuple):
    """The estimated pelvis orientation: ``rotation`` world from pelvis (3, 3), z up; and
    the accelerometer's reading low-passed (:data:`TAU_A`), pelvis frame [m/s²] (None
    before the first: the low-pass then starts from g along the estimate's up)."""

    rotation: Array
    specific_force: Array | None = None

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
    trust: float = TRUST,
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
        trust: The accelerometer corrects only while its reading is within this fraction
            of g (``math.inf``: always).

    The arithmetic is compiled: :func:`shortcycle.feedback.period.attitude_step`.
    """
    R_out, f_out = np.empty((3, 3)), np.empty(3)
    f = np.full(3, np.nan) if attitude.specific_force is None else _vector(attitude.specific_force)
    a = np.zeros(3) if acceleration is None else _vector(acceleration)
    rotation = np.asarray(attitude.rotation, dtype=np.float64)
    gyro, accelerometer = _vector(gyro), _vector(accelerometer)
    attitude_step(rotation, f, gyro, accelerometer, a, dt, dt / TAU_A, G, k_p, trust, R_out, f_out)
    return Attitude(R_out, f_out)


def _vector(x: Array) -> Array:
    return np.asarray(x, dtype=np.float64)
