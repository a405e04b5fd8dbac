"""Sole trajectories of both feet and the support phase, sampled in time."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from shortcycle.footsteps.footstep import Pose2D, Side
from shortcycle.footsteps.step import Step
from shortcycle.references.timeline import Item
from shortcycle.swing.trajectory import swing_height

Array = NDArray[np.float64]

#: The support phases of the pattern: left support, right support, double support, standing.
PHASES = ("LS", "RS", "DS", "STAND")


@dataclass(frozen=True)
class FeetReference:
    """Sole poses of both feet, world frame.

    Attributes:
        pose: (x [m], y [m], z [m], yaw [rad]) per sample and side, shape (m, 2, 4);
            side 0 is left, 1 is right. z is the sole height above the floor.
        velocity: Time derivative of ``pose``, shape (m, 2, 4).
    """

    pose: Array
    velocity: Array


def _side_index(side: Side) -> int:
    return 0 if side is Side.LEFT else 1


def feet_reference(
    items: tuple[Item, ...], feet: dict[Side, Pose2D], t: Array, step_height: float
) -> FeetReference:
    """Sample both soles at times ``t`` [s].

    Args:
        items: The timeline.
        feet: Sole poses before the first item, world frame.
        t: Sample times [s], shape (m,).
        step_height: Peak swing height [m].
    """
    m = t.shape[0]
    pose = np.zeros((m, 2, 4))
    velocity = np.zeros((m, 2, 4))
    for side in Side:
        p = feet[side]
        pose[:, _side_index(side), :] = (p.x, p.y, 0.0, p.yaw)
    t_last = float(t.max()) if t.shape[0] else -np.inf
    for item in items:
        if not isinstance(item, Step) or item.t_lift >= t_last:
            continue  # a step that lifts off after the last sample changes no sample
        j = _side_index(item.swing_side)
        after = t >= item.t_land
        pose[after, j, :] = (item.target.x, item.target.y, 0.0, item.target.yaw)
        velocity[after, j, :] = 0.0
        inside = (t > item.t_lift) & (t < item.t_land)
        if inside.any():
            ti = t[inside]
            xyyaw = item.plan.position(ti)
            dxyyaw = item.plan.velocity(ti)
            z, dz, _ = swing_height(ti, item.t_lift, item.t_land, step_height)
            pose[inside, j, :] = np.column_stack([xyyaw[:, :2], z, xyyaw[:, 2]])
            velocity[inside, j, :] = np.column_stack([dxyyaw[:, :2], dz, dxyyaw[:, 2]])
    return FeetReference(pose=pose, velocity=velocity)


def phase_labels(items: tuple[Item, ...], t: Array) -> list[str]:
    """Phase at times ``t``: "LS" left support, "RS" right support, "DS", "STAND"."""
    labels = ["STAND"] * t.shape[0]
    for item in items:
        if not isinstance(item, Step):
            continue
        for i, ti in enumerate(t):
            if item.t_begin <= ti < item.t_end:
                if item.t_lift <= ti < item.t_land:
                    labels[i] = "LS" if item.support_side is Side.LEFT else "RS"
                else:
                    labels[i] = "DS"
    return labels
