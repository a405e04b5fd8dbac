"""The walk as a sequence of steps, stop periods and standing (spec Sec. 3 (b), Fig. 4).

Every cycle the timeline is designed to cover the generated interval plus
tp1 + tp2 = 2.3 s:

(a) with enough commanded steps, the step being generated and as many
    following steps as fill the time;
(b), (c) with too few, all commanded steps, then a stop period, then standing
    still for the rest;
(d) when the step being generated brings the robot to a stop, the stop
    period and then standing still.

A stop period waits for the CoM to settle; once it has begun it cannot be
interrupted by a new step. Standing still can: a new step may start at the
first instant not yet generated.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.footsteps.step import Step


@dataclass(frozen=True)
class Rest:
    """Both feet on the floor, ZMP reference between the sole centres.

    Attributes:
        t_begin: Start time [s].
        t_end: End time [s]; ``math.inf`` for standing still until told otherwise.
        feet: Sole poses, world frame.
        is_stop: True for a stop period (cannot be interrupted), False for standing.
    """

    t_begin: float
    t_end: float
    feet: tuple[Pose2D, Pose2D]  # (left, right)
    is_stop: bool

    @property
    def kind(self) -> str:
        """ "stop" or "stand"."""
        return "stop" if self.is_stop else "stand"


Item = Step | Rest

#: Supplies the footstep after the ones given so far: called with the number of
#: footsteps already taken from it, the current sole poses, and the foot that
#: swung last (None when standing). Returns None when it has no more.
FootstepSource = Callable[[int, dict[Side, Pose2D], Side | None], Footstep | None]

#: Turns a footstep into the one to take, given the time its step would begin
#: and the sole poses before it (landing region, adjustments).
FootstepFilter = Callable[[Footstep, float, dict[Side, Pose2D]], Footstep]

#: Items a timeline holds at the most.
MAX_ITEMS = 64


def item_kind(item: Item) -> str:
    """The kind of a timeline item: "step", "stop" or "stand"."""
    return "step" if isinstance(item, Step) else item.kind


def next_step(items: tuple[Item, ...], side: Side, t: float) -> Step | None:
    """The first step of the ``side`` foot in ``items`` that touches down after ``t`` [s]
    (the one in the air, or the next), or None."""
    return next((i for i in items if isinstance(i, Step) and i.swing_side is side and i.t_land > t), None)


def step_from_footstep(
    footstep: Footstep,
    t_begin: float,
    feet: dict[Side, Pose2D],
    walking: bool,
    start_duration: float,
    xy_start: float,
    xy_end: float,
) -> Step:
    """The step that takes ``footstep``, starting at ``t_begin`` [s].

    Its first double support is half of ``footstep.double_support`` when
    walking, or ``start_duration`` when it starts a walk; then the ZMP rests
    between the feet for the first half of it.
    """
    half = 0.5 * footstep.double_support
    return Step.design(
        swing_side=footstep.side,
        t_begin=t_begin,
        first_double_support=half if walking else start_duration,
        single_support=footstep.duration - footstep.double_support,
        last_double_support=half,
        support=feet[footstep.side.other],
        swing_start=feet[footstep.side],
        target=footstep.pose,
        xy_start=xy_start,
        xy_end=xy_end,
        zmp_hold=0.0 if walking else 0.5 * start_duration,
    )


def design_timeline(
    t_now: float,
    t_until: float,
    committed: tuple[Item, ...],
    feet: dict[Side, Pose2D],
    source: FootstepSource,
    start_duration: float,
    stop_duration: float,
    xy_start: float,
    xy_end: float,
    prepare: FootstepFilter | None = None,
    finish: Callable[[Step], Step] | None = None,
    max_items: int = MAX_ITEMS,
) -> tuple[Item, ...]:
    """Design the walk from ``t_now`` to at least ``t_until`` [s].

    Args:
        t_now: First instant not yet generated [s].
        t_until: The timeline must reach this time [s].
        committed: Items that have begun (their timing is fixed), in order.
        feet: Sole poses before the first committed item, world frame.
        source: Where the next footsteps come from.
        start_duration: First double support of a walk started from rest [s].
        stop_duration: Length of the stop period [s].
        xy_start, xy_end: Fractions of the single support bounding the
            horizontal swing motion.
        prepare: Applied to every footstep from the source before its step is designed.
        finish: Applied to every step designed from a footstep (free-leg limits).
    """
    start = resume(t_now, committed, feet)
    items, feet, t = list(start.items), start.feet, start.t
    last_swing, walking = start.last_swing, start.walking
    taken = 0
    while t < t_until and len(items) < max_items:
        footstep = source(taken, feet, last_swing)
        if footstep is None:
            items += walk_end(t, feet, walking, stop_duration)
            break
        taken += 1
        if prepare is not None:
            footstep = prepare(footstep, t, feet)
        step = step_from_footstep(footstep, t, feet, walking, start_duration, xy_start, xy_end)
        if finish is not None:
            step = finish(step)
        items.append(step)
        feet[step.swing_side] = step.target
        last_swing, walking = step.swing_side, True
        t = step.t_end
    return tuple(items)


@dataclass(frozen=True)
class Resume:
    """Where the design of new steps begins.

    Attributes:
        items: The committed items the timeline keeps (standing still at the end is
            dropped: a new step may interrupt it).
        feet: Sole poses after them, world frame (a new dict).
        last_swing: The foot that swung last, or None.
        walking: Whether the last item kept is a step.
        t: The time the next item begins [s].
    """

    items: tuple[Item, ...]
    feet: dict[Side, Pose2D]
    last_swing: Side | None
    walking: bool
    t: float


def resume(t_now: float, committed: tuple[Item, ...], feet: dict[Side, Pose2D]) -> Resume:
    """Where new steps start after the ``committed`` items (see :func:`design_timeline`)."""
    feet = dict(feet)
    last_swing: Side | None = None
    walking = False
    t = t_now
    for item in committed:
        if isinstance(item, Step):
            feet[item.swing_side] = item.target
            last_swing, walking = item.swing_side, True
        else:
            walking = False
        t = item.t_end
    if committed and isinstance(committed[-1], Rest) and not committed[-1].is_stop:
        return Resume(committed[:-1], feet, last_swing, walking, t_now)  # design anew from now
    return Resume(committed, feet, last_swing, walking, t)


def walk_end(t: float, feet: dict[Side, Pose2D], walking: bool, stop_duration: float) -> tuple[Rest, ...]:
    """What follows the last step at ``t`` [s] when the commands give no more: a stop period
    after a walk, then standing still (rules b-d)."""
    pair = (feet[Side.LEFT], feet[Side.RIGHT])
    stand = t + stop_duration if walking else t
    rests = (Rest(t, stand, pair, is_stop=True),) if walking else ()
    return (*rests, Rest(stand, math.inf, pair, is_stop=False))
