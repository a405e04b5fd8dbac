"""The landing region relative to the support foot (paper Sec. 6, Fig. 7).

Inside the region a landing change during the swing needs no leg
interference check. See :class:`~shortcycle.parameters.LandingParameters`
for its definition and the JVRC-1 defaults.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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
    """The landing moved to the nearest point of the region (yaw first, then the lateral
    bounds, then the disc, which keeps the lateral bounds)."""
    if not all(math.isfinite(v) for v in (landing.x, landing.y, landing.yaw)):
        raise ValueError("landing is not finite")
    dx, e, theta = region_coordinates(landing, support, swing_side)
    theta_c = min(max(theta, -region.max_yaw_in), region.max_yaw_out)
    low = max(spacing - 0.5 * region.band, region.min_distance + region.min_distance_per_yaw * abs(theta_c))
    e_c = min(max(e, low), spacing + 0.5 * region.band)
    dx_c = dx
    r = math.hypot(dx_c, e_c - spacing)
    if r > region.radius:
        scale = region.radius / r
        dx_c, e_c = dx_c * scale, spacing + (e_c - spacing) * scale
        e_c = max(e_c, low)
        dx_c = math.copysign(
            min(abs(dx_c), math.sqrt(max(region.radius**2 - (e_c - spacing) ** 2, 0.0))), dx_c
        )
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
