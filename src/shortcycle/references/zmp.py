"""Target ZMP: at the support sole centre in single support, moving at constant
velocity to the next sole centre in double support (spec Sec. 6)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from shortcycle.footsteps.step import Step
from shortcycle.references.timeline import Item

Array = NDArray[np.float64]


def zmp_breakpoints(items: tuple[Item, ...]) -> tuple[Array, Array]:
    """Corners of the piecewise-linear ZMP reference.

    Returns:
        Times [s], shape (m,), and ZMP positions (x, y) in the world frame [m], shape (m, 2).
    """
    times: list[float] = []
    points: list[tuple[float, float]] = []
    for item in items:
        if isinstance(item, Step):
            start = item.support.midpoint(item.swing_start)
            end = item.support.midpoint(item.target)
            s = item.support
            times += [item.t_begin, item.t_begin + item.zmp_hold, item.t_lift, item.t_land, item.t_end]
            points += [(start.x, start.y), (start.x, start.y), (s.x, s.y), (s.x, s.y), (end.x, end.y)]
        else:
            mid = item.feet[0].midpoint(item.feet[1])
            times += [item.t_begin, min(item.t_end, item.t_begin + 1e6)]
            points += [(mid.x, mid.y), (mid.x, mid.y)]
    return np.array(times), np.array(points)


def zmp_reference(items: tuple[Item, ...], t: Array) -> Array:
    """ZMP reference in the world frame [m] at times ``t`` [s] -> shape (len(t), 2)."""
    bt, bp = zmp_breakpoints(items)
    out = np.empty((t.shape[0], 2))
    out[:, 0] = np.interp(t, bt, bp[:, 0])
    out[:, 1] = np.interp(t, bt, bp[:, 1])
    return out
