"""A velocity change reaches the step in the air only as far as the ZMP tolerance allows.

With a joystick the velocity planner asks for a new landing of the step in the air every
cycle (Sec. 6). A sudden change of velocity moves that landing by ``Δv T`` at once, the ZMP
reference with it from the touch-down on, and preview control answers at once: the ZMP
leaves ptor and the foot placement adjustment (Sec. 7) pulls the landing back, cycle after
cycle, each time generating the cycle again. Here the landing moves each cycle from the one
commanded so far towards the one asked for by at most the distance whose ZMP change stays
within what the tolerance leaves (eqs. 16-17 turned around, as eq. 18 does for the
adjustment); the rest of the change is left to the next step, which the planner places from
where this one lands, at the new velocity. The yaw is left to the free-leg limits.
"""

from __future__ import annotations

import math

from shortcycle.footsteps.footstep import Pose2D


def landing_reach(peak_response: float, tolerance: float, error: float) -> float:
    """How far [m] a landing may move within one cycle.

    Args:
        peak_response: Largest ZMP error change [m] over the samples the adjustment checks
            for a unit move [m] of the ZMP reference from the touch-down on.
        tolerance: ptor [m].
        error: The worst ZMP error of the last cycle [m].

    Returns:
        ``(tolerance - error) / peak_response``, 0 if the error already fills the tolerance,
        infinite if the touch-down is beyond the preview.
    """
    room = max(tolerance - error, 0.0)
    if not peak_response > 0.0:
        return math.inf
    return room / peak_response


def towards(before: Pose2D, requested: Pose2D, reach: float) -> Pose2D:
    """``requested`` [m, rad], or the point at distance ``reach`` [m] from ``before`` on the
    way to it (x, y; the yaw as requested)."""
    dx, dy = requested.x - before.x, requested.y - before.y
    distance = math.hypot(dx, dy)
    if distance <= reach:
        return requested
    f = reach / distance
    return Pose2D(before.x + f * dx, before.y + f * dy, requested.yaw)
