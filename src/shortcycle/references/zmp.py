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
    xs: list[float] = []
    ys: list[float] = []
    for item in items:
        if isinstance(item, Step):
            s, a, b = item.support, item.swing_start, item.target
            start_x, start_y = 0.5 * (s.x + a.x), 0.5 * (s.y + a.y)  # the midpoints of the feet
            end_x, end_y = 0.5 * (s.x + b.x), 0.5 * (s.y + b.y)
            t_lift = item.t_begin + item.first_double_support
            t_land = t_lift + item.single_support
            times += (
                item.t_begin,
                item.t_begin + item.zmp_hold,
                t_lift,
                t_land,
                t_land + item.last_double_support,
            )
            xs += (start_x, start_x, s.x, s.x, end_x)
            ys += (start_y, start_y, s.y, s.y, end_y)
        else:
            left, right = item.feet
            mid_x, mid_y = 0.5 * (left.x + right.x), 0.5 * (left.y + right.y)
            times += (item.t_begin, min(item.t_end, item.t_begin + 1e6))
            xs += (mid_x, mid_x)
            ys += (mid_y, mid_y)
    return np.array(times), np.column_stack([xs, ys]) if times else np.zeros((0, 2))


def zmp_reference(items: tuple[Item, ...], t: Array) -> Array:
    """ZMP reference in the world frame [m] at times ``t`` [s] -> shape (len(t), 2)."""
    bt, x, y = _corners(items)
    out = np.empty((t.shape[0], 2))
    out[:, 0] = np.interp(t, bt, x)
    out[:, 1] = np.interp(t, bt, y)
    return out


#: Corners of the timelines sampled last, by the identities of their items (the items are
#: kept with them, so no identity is reused): every cycle samples the timeline of the cycle
#: before again, with the same items, mostly. An exact memo: a timeline's corners depend on
#: its items alone.
_CORNERS: dict[tuple[int, ...], tuple[tuple[Item, ...], Array, Array, Array]] = {}
_CORNERS_SIZE = 8


def _corners(items: tuple[Item, ...]) -> tuple[Array, Array, Array]:
    """:func:`zmp_breakpoints` of ``items``: times, x and y, each shape (m,)."""
    key = tuple(map(id, items))
    known = _CORNERS.get(key)
    if known is None:
        bt, bp = zmp_breakpoints(items)
        if len(_CORNERS) >= _CORNERS_SIZE:
            _CORNERS.clear()
        known = _CORNERS[key] = (items, bt, np.ascontiguousarray(bp[:, 0]), np.ascontiguousarray(bp[:, 1]))
    return known[1], known[2], known[3]
