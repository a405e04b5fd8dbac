"""ZMP measured by the two sole force/torque sensors.

The controller places the measurement on the soles in the plan's frame
(:func:`zmp_on_feet`): the sole the plan loads where the plan put it down, the other from
it by the encoders' kinematics (:mod:`shortcycle.feedback.soles`); a robot knows where its
soles are only relative to itself, and the pattern's reference is in the plan's frame.
Placed with the soles' true world positions instead, a slow slip of the robot on the floor
reads as a ZMP error that the torso feedback and the adjustment try to fix (measured: the
robot walking a circle drifted 4 mm from its plan in 60 s, 38 mm in 150 s, and fell at
179 s).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: Below this vertical force [N] a foot is taken as unloaded.
LOADED = 20.0


def measured_zmp(sole_force: Array, sole_torque: Array, sole_position: Array) -> Array:
    """ZMP on the floor z = 0 [m] from the ground reactions on both soles (world frame).

    Args:
        sole_force: Force on each sole [N], shape (2, 3).
        sole_torque: Torque about each sole frame origin [N m], shape (2, 3).
        sole_position: Sole frame origins [m], shape (2, 3).

    Returns:
        (x, y), NaN when neither foot is loaded.
    """
    fz = nx = ny = 0.0
    # a dozen scalars: Python floats are quicker than numpy's
    forces, torques, positions = (np.asarray(x).tolist() for x in (sole_force, sole_torque, sole_position))
    for f, tau, p in zip(forces, torques, positions, strict=True):
        if f[2] > LOADED:
            fz += f[2]
            nx += tau[0] + p[1] * f[2] - p[2] * f[1]  # (n + p x f)_x
            ny += tau[1] + p[2] * f[0] - p[0] * f[2]  # (n + p x f)_y
    if fz == 0.0:
        return np.full(2, np.nan)
    return np.array([-ny / fz, nx / fz])


def zmp_on_feet(sole_force_local: Array, sole_torque_local: Array, feet: Array) -> Array:
    """ZMP [m] in the plan's frame from the sole sensors, each sole where ``feet`` puts it.

    Args:
        sole_force_local: Ground reaction force on each sole in its own frame [N], (2, 3).
        sole_torque_local: Its torque about the sole frame origin, same frame [N m], (2, 3).
        feet: Sole poses (x, y, yaw) [m, rad] in the plan's frame at this instant, (2, 3),
            left, right (:func:`shortcycle.feedback.soles.soles_on_floor`); the soles taken
            flat (a loaded sole is).

    Returns:
        (x, y), NaN when neither foot is loaded.
    """
    force, torque = np.empty((2, 3)), np.empty((2, 3))
    positions = np.zeros((2, 3))
    for i in range(2):
        c, s = np.cos(feet[i, 2]), np.sin(feet[i, 2])
        f, n = sole_force_local[i], sole_torque_local[i]
        force[i] = (c * f[0] - s * f[1], s * f[0] + c * f[1], f[2])
        torque[i] = (c * n[0] - s * n[1], s * n[0] + c * n[1], n[2])
        positions[i, :2] = feet[i, :2]
    return measured_zmp(force, torque, positions)
