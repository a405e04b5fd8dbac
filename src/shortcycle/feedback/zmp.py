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

from collections.abc import Iterable, Sequence

import numpy as np
from numpy.typing import NDArray

from shortcycle.feedback.period import zmp_of_soles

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
    lists = (np.asarray(x).tolist() for x in (sole_force, sole_torque, sole_position))
    return _zmp(zip(*lists, strict=True))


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
    wrench = (np.asarray(x, dtype=np.float64) for x in (sole_force_local, sole_torque_local, feet))
    out = np.empty(2)
    zmp_of_soles(*wrench, LOADED, out)
    return out


#: A sole's force [N], torque [N m] and position [m], three Python floats each.
Wrench = tuple[Sequence[float], Sequence[float], Sequence[float]]


def _zmp(wrenches: Iterable[Wrench]) -> Array:
    """:func:`measured_zmp` of the soles' wrenches (world frame), on Python floats."""
    fz = nx = ny = 0.0
    for f, tau, p in wrenches:
        if f[2] > LOADED:
            fz += f[2]
            nx += tau[0] + p[1] * f[2] - p[2] * f[1]  # (n + p x f)_x
            ny += tau[1] + p[2] * f[0] - p[0] * f[2]  # (n + p x f)_y
    if fz == 0.0:
        return np.full(2, np.nan)
    return np.array([-ny / fz, nx / fz])
