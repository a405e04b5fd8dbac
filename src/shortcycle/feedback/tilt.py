"""CoM deviation of a robot tipping about a sole edge, from the pelvis IMU (beyond the paper).

With stiff joint servos the robot follows its joint targets, so the CoM of
the executed posture differs from the real one mainly when the whole robot
rotates about the edge of a sole: when a push asks for a ZMP outside the
support. The pattern cannot represent that rotation (it assumes flat feet),
but the IMU measures it. A rigid rotation by the small rotation vector
``r`` (world frame) about a pivot on the floor moves a point ``h`` above the
pivot horizontally by ``r x (0, 0, h)``, i.e. ``(h r_y, -h r_x)``, at the
velocity ``(h ω_y, -h ω_x)`` for the angular velocity ``ω``.

In walking without disturbance the pelvis follows its planned orientation
to 0.05 degrees (under a millimetre at the CoM) and turns at up to 0.03 rad/s
(25 mm/s at the CoM); after a push the deviation reaches tens of millimetres
and tenths of a metre per second within 50 ms. The generator uses it to choose landings
(the ``com_deviation`` input of :meth:`PatternGenerator.cycle`); its start state stays the
paper's (eq. 15).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

Array = NDArray[np.float64]


def tilt_com_deviation(
    base_quaternion_wxyz: Array, planned_rpy: Array, gyro_in_pelvis: Array, com_height: float
) -> tuple[Array, Array]:
    """Horizontal CoM displacement and velocity caused by the measured pelvis tilt.

    Args:
        base_quaternion_wxyz: Measured pelvis orientation, quaternion **w, x, y, z**.
        planned_rpy: Planned pelvis roll, pitch, yaw [rad] (``Rz Ry Rx``).
        gyro_in_pelvis: Measured pelvis angular velocity in the pelvis frame [rad/s].
        com_height: CoM height above the floor, the pivot height [m].

    Returns:
        Displacement [m] and velocity [m/s] of the CoM, world (x, y), each shape (2,).
    """
    w, x, y, z = (float(c) for c in base_quaternion_wxyz)
    rotation_measured = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
    rotation_planned = pin.rpy.rpyToMatrix(*(float(a) for a in planned_rpy))
    r = pin.log3(rotation_measured @ rotation_planned.T)  # tilt, world frame [rad]
    omega = rotation_measured @ np.asarray(gyro_in_pelvis, dtype=float)  # world frame [rad/s]
    h = com_height
    return np.array([h * r[1], -h * r[0]]), np.array([h * omega[1], -h * omega[0]])


def predicted_deviation_state(displacement: Array, velocity: Array, horizon: float) -> Array:
    """The deviation carried ``horizon`` [s] ahead at constant velocity, as a CoM state
    [position; velocity; acceleration] x (x, y), shape (3, 2) (acceleration taken as 0,
    as eq. (15) does for the torso correction)."""
    return np.array([displacement + velocity * horizon, velocity, np.zeros(2)])
