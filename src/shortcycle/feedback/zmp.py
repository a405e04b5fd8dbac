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
    loaded = sole_force[:, 2] > LOADED
    if not loaded.any():
        return np.full(2, np.nan)
    f = sole_force[loaded]
    n = sole_torque[loaded] + np.cross(sole_position[loaded], f)
    F, N = f.sum(axis=0), n.sum(axis=0)
    return np.array([-N[1] / F[2], N[0] / F[2]])
