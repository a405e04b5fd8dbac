"""ZMP measured by the two sole force/torque sensors."""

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
