"""The landing region relative to the support foot (paper Sec. 6, Fig. 7).

Inside the region a landing change during the swing needs no leg
interference check. See :class:`~shortcycle.parameters.LandingParameters`
for its definition and the JVRC-1 defaults.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shortcycle.exceptions import InputError
from shortcycle.footsteps.footstep import Pose2D, Side, wrap_angle
from shortcycle.parameters import LandingParameters


@dataclass(frozen=True)
class Clamp:
    """A landing moved into the region.

    Attributes:
        pose: The landing inside the region, world frame.
        clamped: True if it had to be moved.
        message: What was moved, in words ("" when nothing was).
    """

    pose: Pose2D
    clamped: bool
    message: str


def region_coordinates(landing: Pose2D, support: Pose2D, swing_side: Side) -> tuple[float, float, float]:
    """(dx [m], e [m], θ [rad]) of a landing in the support frame: forward, lateral outwards, relative
    yaw outwards."""
    dx, dy, dyaw = landing.relative_to(support)
    s = swing_side.sign
    return dx, s * dy, s * dyaw


def is_inside(
    landing: Pose2D,
    support: Pose2D,
    swing_side: Side,
    region: LandingParameters,
    spacing: float,
    tol: float = 1e-9,
) -> bool:
    """True if the landing lies in the region (with ``tol`` [m, rad] of slack)."""
    dx, e, theta = region_coordinates(landing, support, swing_side)
    return (
        -region.max_yaw_in - tol <= theta <= region.max_yaw_out + tol
        and abs(e - spacing) <= 0.5 * region.band + tol
        and e >= region.min_distance + region.min_distance_per_yaw * abs(theta) - tol
        and math.hypot(dx, e - spacing) <= region.radius + tol
    )


def clamp_landing(
    landing: Pose2D, support: Pose2D, swing_side: Side, region: LandingParameters, spacing: float
) -> Clamp:
    """The landing moved to the nearest point of the region: its relative yaw clamped to the
    yaw range, then its position moved to the nearest point of the region at that yaw (the disc
    cut by the band and by the minimum distance, see :func:`nearest_in_slice`).

    Raises:
        ValueError: If the landing is not finite, or the region is empty at that yaw (parameters
            whose minimum distance leaves the band, or a band outside the disc).
    """
    if not all(math.isfinite(v) for v in (landing.x, landing.y, landing.yaw)):
        raise InputError("landing", "is not finite")
    dx, e, theta = region_coordinates(landing, support, swing_side)
    theta_c = min(max(theta, -region.max_yaw_in), region.max_yaw_out)
    low = max(spacing - 0.5 * region.band, region.min_distance + region.min_distance_per_yaw * abs(theta_c))
    dx_c, e_c = nearest_in_slice(dx, e, low, spacing + 0.5 * region.band, spacing, region.radius)
    moved = abs(dx_c - dx) > 1e-9 or abs(e_c - e) > 1e-9 or abs(theta_c - theta) > 1e-9
    s = swing_side.sign
    pose = support.compose(dx_c, s * e_c, s * theta_c)
    pose = Pose2D(pose.x, pose.y, support.yaw + wrap_angle(pose.yaw - support.yaw))
    message = ""
    if moved:
        message = (
            f"{swing_side.value} landing ({landing.x:.3f}, {landing.y:.3f}, {landing.yaw:.3f}) "
            "is outside the "
            f"landing region; clamped to ({pose.x:.3f}, {pose.y:.3f}, {pose.yaw:.3f})"
        )
    return Clamp(pose, moved, message)


def nearest_in_slice(
    dx: float, e: float, low: float, high: float, centre: float, radius: float
) -> tuple[float, float]:
    """The nearest point to ``(dx, e)`` of the disc of ``radius`` around ``(0, centre)`` cut by the
    band ``low <= e <= high``.

    The set is convex; from outside, its nearest point has the circle or a band line active: it
    is the point's projection on the circle if that lies in the band (only when the point is
    outside the disc), or its projection on one of the band's chords (clipped to the chord, which
    covers the corners). The nearest of these candidates is the answer.

    Raises:
        ValueError: If the set is empty.
    """
    h = e - centre
    r = math.hypot(dx, h)  # one test of the disc for both branches (consistent at its edge)
    if low <= e <= high and r <= radius:
        return dx, e
    candidates: list[tuple[float, float]] = []
    if r > radius:
        on_circle = (dx * radius / r, centre + h * radius / r)
        if low <= on_circle[1] <= high:
            candidates.append(on_circle)
    if low <= high:
        for line in (low, high):
            offset = line - centre
            if abs(offset) <= radius:
                half = math.sqrt(radius * radius - offset * offset)
                candidates.append((min(max(dx, -half), half), line))
    if not candidates:
        raise InputError(
            "landing",
            f"the landing region is empty: band [{low:.3f}, {high:.3f}] m outside the disc of "
            f"{radius:.3f} m around {centre:.3f} m",
        )
    return min(candidates, key=lambda p: (p[0] - dx) ** 2 + (p[1] - e) ** 2)
