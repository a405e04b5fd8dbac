"""Sole trajectories of both feet and the support phase, sampled in time."""

from __future__ import annotations

import bisect
import itertools
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from shortcycle.footsteps.footstep import Pose2D, Side
from shortcycle.footsteps.step import Step
from shortcycle.references.timeline import Item
from shortcycle.swing.cubic import Cubic
from shortcycle.swing.trajectory import SwingPlan, swing_height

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

    A sole rests where it is until its first step lifts it; a step moves it along its plan
    (:class:`~shortcycle.swing.trajectory.SwingPlan`, :func:`~shortcycle.swing.trajectory.swing_height`)
    strictly between lift-off and touch-down, and leaves it on its target from touch-down on.
    The samples are split, in time order, into the stretches where each foot rests or swings
    on one cubic; a resting stretch is filled at once, the swings' by one compiled loop
    (:func:`_fill_swings`). A
    timeline with a swing whose touch-down was brought forward in the air (``Step.descent``,
    only while the robot recovers from a push) is sampled item by item.

    Args:
        items: The timeline.
        feet: Sole poses before the first item, world frame.
        t: Sample times [s], shape (m,).
        step_height: Peak swing height [m].
    """
    m = t.shape[0]
    if m == 0:
        return FeetReference(pose=np.zeros((0, 2, 4)), velocity=np.zeros((0, 2, 4)))
    order = np.argsort(t, kind="stable")
    times = t[order]
    ordered = times.tolist()
    t_last = ordered[-1]
    both = np.zeros((m, 2, 8))  # pose then velocity, in time order until the end
    swings: list[_Swing] = []
    for j, side in enumerate(SIDES):
        # a step that lifts off after the last sample changes no sample
        steps = [i for i in items if isinstance(i, Step) and i.swing_side is side and i.t_lift < t_last]
        if not _in_sequence(steps) or any(s.descent is not None for s in steps):
            return _feet_item_by_item(items, feet, t, step_height)
        rest, begin = feet[side], 0
        for step in steps:
            lift = bisect.bisect_right(ordered, step.t_lift)  # first sample after lift-off
            land = bisect.bisect_left(ordered, step.t_land, lift)  # first sample from touch-down on
            both[begin:lift, j, :4] = (rest.x, rest.y, 0.0, rest.yaw)
            _add_swings(swings, step, step.plan, ordered, lift, land, j)
            rest, begin = step.target, land
        both[begin:, j, :4] = (rest.x, rest.y, 0.0, rest.yaw)
    if swings:
        _fill_swings(_swing_parts(swings, ordered), times, step_height, both)
    result = np.empty_like(both)
    result[order] = both
    return FeetReference(pose=result[:, :, :4], velocity=result[:, :, 4:])


#: The feet in the order of the sides of :class:`FeetReference`.
SIDES = (Side.LEFT, Side.RIGHT)


@dataclass(frozen=True)
class _Swing:
    """Samples ``start:stop`` (in time order) of foot ``side`` in the swing of ``step``, on
    ``cubic`` of its plan."""

    step: Step
    cubic: Cubic
    start: int
    stop: int
    side: int


def _add_swings(
    swings: list[_Swing], step: Step, plan: SwingPlan, ordered: list[float], start: int, stop: int, side: int
) -> None:
    """The swing samples ``start:stop`` of ``step`` split by the cubic of ``plan`` they lie on
    (:meth:`SwingPlan.evaluate`: before a replan, the plan it replaced)."""
    if start >= stop:
        return
    if plan.before is not None:
        replanned = bisect.bisect_left(ordered, plan.cubic.t0, start, stop)  # first sample on the replan
        _add_swings(swings, step, plan.before, ordered, start, replanned, side)
        start = replanned
    if start < stop:
        swings.append(_Swing(step, plan.cubic, start, stop, side))


def _swing_parts(swings: list[_Swing], ordered: list[float]) -> Array:
    """One row per stretch of ``swings`` on one side of its swing's top, for
    :func:`_fill_swings`: the samples ``begin``, ``end`` (in time order), the foot, and
    what depends on the swing alone (computed once a swing): its cubic's ``t0``, ``t1`` and
    coefficients ``c0``, ``c1``, ``c2``, ``c3`` (x, y, yaw each), the half duration of the
    single support, and for the height the nearer end (lift-off going up, touch-down coming
    down) and its sign."""
    rows: list[list[float]] = []
    for swing in swings:
        cubic, step = swing.cubic, swing.step
        half = 0.5 * (step.t_land - step.t_lift)
        top = bisect.bisect_left(
            ordered, step.t_lift + half, swing.start, swing.stop
        )  # first sample going down
        c0, c1, c2, c3 = cubic.c.tolist()
        common = [cubic.t0, cubic.t1, half, *c0, *c1, *c2, *c3]
        for begin, end, rising in ((swing.start, top, True), (top, swing.stop, False)):
            if begin < end:
                # height from the nearer end: t - t_lift going up, t_land - t = -(t - t_land) coming down
                sign = 1.0 if rising else -1.0
                end_time = step.t_lift if rising else step.t_land
                rows.append([begin, end, swing.side, *common, end_time, sign])
    return np.array(rows)


@njit(cache=True)
def _fill_swings(parts, times, height, both):
    """Sole pose and velocity (x, y, z, yaw; then their rates) of the swinging feet into
    ``both[i, side]`` (shape (m, 2, 8)) at the samples ``times[i]`` [s] of each row of
    ``parts`` (:func:`_swing_parts`), ``height`` [m] the swings' peak:
    :func:`~shortcycle.swing.cubic.evaluate_cubic` and
    :func:`~shortcycle.swing.trajectory.swing_height` with the same arithmetic, sample by
    sample (``tests/test_design_memo.py`` compares the bits with the item-by-item sampling)."""
    for p in range(parts.shape[0]):
        row = parts[p]
        side = int(row[2])
        t0, t1, half = row[3], row[4], row[5]
        end, sign = row[18], row[19]
        span, slope = max(t1 - t0, 0.0), sign * height * 6.0
        for i in range(int(row[0]), int(row[1])):
            t = times[i]
            tau = min(max(t - t0, 0.0), span)
            moving = t >= t0 and t <= t1
            for j, column in ((0, 0), (1, 1), (2, 3)):
                c1, c2, c3 = row[9 + j], row[12 + j], row[15 + j]
                both[i, side, column] = row[6 + j] + tau * (c1 + tau * (c2 + tau * c3))
                both[i, side, 4 + column] = c1 + tau * (2.0 * c2 + 3.0 * tau * c3) if moving else 0.0
            s = min((t - end) * sign / half, 1.0)  # > 0 inside the swing: np.clip(s, 0, 1)
            both[i, side, 2] = height * s * s * (3.0 - 2.0 * s)
            both[i, side, 6] = slope * s * (1.0 - s) / half


def _in_sequence(steps: list[Step]) -> bool:
    """Whether each step lands after it lifts, and lifts the foot after the one before landed it."""
    return all(s.t_lift < s.t_land for s in steps) and all(
        a.t_land <= b.t_lift for a, b in itertools.pairwise(steps)
    )


def _feet_item_by_item(
    items: tuple[Item, ...], feet: dict[Side, Pose2D], t: Array, step_height: float
) -> FeetReference:
    """:func:`feet_reference` of any timeline, one item after the other (the later
    overwriting the earlier)."""
    m = t.shape[0]
    pose = np.zeros((m, 2, 4))
    velocity = np.zeros((m, 2, 4))
    for side in Side:
        p = feet[side]
        pose[:, _side_index(side), :] = (p.x, p.y, 0.0, p.yaw)
    for item in items:
        if not isinstance(item, Step):
            continue
        j = _side_index(item.swing_side)
        after = t >= item.t_land
        pose[after, j, :] = (item.target.x, item.target.y, 0.0, item.target.yaw)
        velocity[after, j, :] = 0.0
        inside = (t > item.t_lift) & (t < item.t_land)
        if inside.any():
            ti = t[inside]
            xyyaw = item.plan.position(ti)
            dxyyaw = item.plan.velocity(ti)
            z, dz, _ = swing_height(ti, item.t_lift, item.t_land, step_height, item.descent)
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
