"""Where a step lands, paper Sec. 6: the commanded landing plus the foot placement
adjustment, inside the landing region (Fig. 7), reached within the free-leg limits
(Table 2), replanned mid-swing. Pure functions on a :class:`LandingBook` (the rules
remember the steps they designed: exact memos, results never depend on them, see
:mod:`shortcycle.footsteps.memo`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from shortcycle.events import EventKind
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.footsteps.landing_book import LandingBook
from shortcycle.footsteps.landing_region import clamp_landing, is_inside
from shortcycle.footsteps.memo import DesignMemo, PlannedStep
from shortcycle.footsteps.step import Step, limit_design
from shortcycle.parameters import GaitParameters, Parameters
from shortcycle.references.timeline import step_from_footstep
from shortcycle.swing.limits import SwingLimits

#: Called with what happened to a landing, in words.
Report = Callable[[EventKind, str], None]


@dataclass(frozen=True)
class LandingRules:
    """The landing region, the free-leg limits and their resolution, and the step keys.

    Attributes:
        params: Generator parameters (landing region in ``params.landing``).
        limits: Free-leg velocity and acceleration limits.
        resolution: Resolution (x, y [m], yaw [rad]) of a landing held back by the limits.
    """

    params: Parameters
    limits: SwingLimits
    resolution: NDArray[np.float64]
    #: What the design of the timeline remembers from cycle to cycle (exact memos: every cycle
    #: designs the same steps ahead again; a result depends on its key alone).
    memo: DesignMemo = field(default_factory=DesignMemo, compare=False, repr=False)

    @staticmethod
    def of(params: Parameters) -> LandingRules:
        lp = params.landing
        return LandingRules(
            params, SwingLimits.of(lp.max_velocity, lp.max_acceleration), np.array(lp.retreat_step)
        )

    def key(self, t_begin: float) -> int:
        """The key of the step that begins at ``t_begin`` [s] (its sample index)."""
        return round(t_begin / self.params.preview.dt)

    def clamp(self, pose: Pose2D, support: Pose2D, side: Side) -> tuple[Pose2D, str | None]:
        """``pose`` moved into the landing region of ``support``, and the clamp's message."""
        clamp = clamp_landing(pose, support, side, self.params.landing, self.params.gait.foot_spacing)
        return clamp.pose, clamp.message if clamp.clamped else None

    def offset_for(
        self, book: LandingBook, key: int, commanded: Pose2D, support: Pose2D, side: Side
    ) -> tuple[float, float] | None:
        """The adjustment [m] of step ``key`` for the commanded landing ``commanded`` (beside
        ``support``): the book's, re-based where the book holds it for another command. The
        share of it that drew the old command back onto the region's edge
        (:func:`held_offset` keeps ``landing - commanded``) is replaced by the share that
        draws the new one there, the rest (what the adjustment added) kept. Without it, a
        command beyond the region then one inside landed short by the first one's overshoot
        (0.35 m asked, region to 0.25 m, then 0.10 m asked: landed at 0.0 m)."""
        offset, old = book.offset(key), book.commanded_landing(key)
        if offset is None or old is None or old == commanded:
            return offset
        new = commanded
        placed_old, moved_old = self.clamp(old, support, side)
        placed_new, moved_new = self.clamp(new, support, side)
        if moved_old is None and moved_new is None:  # both inside: nothing to re-base
            return offset
        dx = (placed_new.x - new.x) - (placed_old.x - old.x)
        dy = (placed_new.y - new.y) - (placed_old.y - old.y)
        return (offset[0] + dx, offset[1] + dy)


def shifted(pose: Pose2D, offset: tuple[float, float] | None) -> Pose2D:
    """``pose`` moved by a world-frame offset (x, y) [m]."""
    if offset is None:
        return pose
    return Pose2D(pose.x + offset[0], pose.y + offset[1], pose.yaw)


def held_offset(book: LandingBook, key: int, commanded: Pose2D, clamped: Pose2D) -> LandingBook:
    """Keep only the part of a step's adjustment that the landing region lets it take
    (anti-windup: an offset beyond the region would have to unwind before it acts)."""
    if book.offset(key) is None:
        return book
    return book.with_offset(key, (clamped.x - commanded.x, clamped.y - commanded.y))


def report_once(book: LandingBook, key: int, kind: EventKind, message: str, report: Report) -> LandingBook:
    """Report the first event of a kind for a step (a clamp held over many cycles is one event)."""
    if book.was_reported(key, kind):
        return book
    report(kind, message)
    return book.with_reported(key, kind)


def plan_footstep(
    rules: LandingRules,
    footstep: Footstep,
    t_begin: float,
    feet: dict[Side, Pose2D],
    walking: bool,
    offset: tuple[float, float] | None,
    gait: GaitParameters,
) -> PlannedStep:
    """The step a footstep of the timeline becomes when it starts at ``t_begin`` [s] from
    ``feet``: its commanded landing plus the book's adjustment ``offset`` [m] of that step,
    clamped to the region (:meth:`LandingRules.clamp`, the held part recorded as
    :func:`held_offset` does),
    :func:`~shortcycle.references.timeline.step_from_footstep`, :func:`limit_designed_step`.

    The result depends on its arguments alone (and is memoised on them): what the book
    records, it returns (:class:`~shortcycle.footsteps.memo.PlannedStep`)."""
    pose, side = footstep.pose, footstep.side
    memo_key = (
        side, pose.x, pose.y, pose.yaw, footstep.duration, footstep.double_support, t_begin,
        *_pose_values(feet[Side.LEFT]), *_pose_values(feet[Side.RIGHT]), walking, offset,
        gait.start_duration, gait.swing_xy_start, gait.swing_xy_end,
    )  # fmt: skip
    known = rules.memo.planned.get(memo_key)
    if known is not None:
        return known
    landing, message = rules.clamp(shifted(pose, offset), feet[side.other], side)
    held = None
    if message is not None and offset is not None:  # as held_offset
        held = (landing.x - pose.x, landing.y - pose.y)
    if message is None and offset is not None:  # the command itself beyond the region: said
        message = _beyond(rules, pose, landing, feet[side.other], side)
    step = step_from_footstep(
        Footstep(side, landing, footstep.duration, footstep.double_support),
        t_begin,
        feet,
        walking,
        gait.start_duration,
        gait.swing_xy_start,
        gait.swing_xy_end,
    )
    step, limit_note = limit_designed_step(rules, step)
    note = message if limit_note is None else limit_note if message is None else f"{message}; {limit_note}"
    planned = PlannedStep(step, rules.key(t_begin), pose, held, note)
    return rules.memo.planned.put(memo_key, planned)


def _beyond(
    rules: LandingRules, commanded: Pose2D, landing: Pose2D, support: Pose2D, side: Side
) -> str | None:
    """What to say of a commanded landing beyond the landing region that its adjustment
    brought inside, to ``landing``; None if the command is inside."""
    if rules.clamp(commanded, support, side)[1] is None:
        return None
    return (
        f"{side.value} landing ({commanded.x:.3f}, {commanded.y:.3f}, {commanded.yaw:.3f}) is outside the "
        f"landing region; the adjustment places it at ({landing.x:.3f}, {landing.y:.3f}, {landing.yaw:.3f})"
    )


def _pose_values(pose: Pose2D) -> tuple[float, float, float]:
    return pose.x, pose.y, pose.yaw


def limit_designed_step(rules: LandingRules, step: Step) -> tuple[Step, str | None]:
    """A step designed before its swing, within the free-leg limits, and a message if its
    landing had to be drawn back."""
    design = (
        step.swing_side,
        step.t_begin,
        step.first_double_support,
        step.single_support,
        step.last_double_support,
        step.support,
        step.swing_start,
        step.target,
        step.ts,
        step.te,
        step.zmp_hold,
    )
    known = rules.memo.limited.get(design)
    if known is not None:
        return known
    limited, moved = limit_design(step, rules.limits, rules.resolution)
    known = (step, None) if not moved else (limited, _drawn_back(rules, limited))
    return rules.memo.limited.put(design, known)


def _drawn_back(rules: LandingRules, step: Step) -> str:
    """What the limits did to a step designed ahead. The landing is drawn back along the
    segment from the swing start, which may itself lie outside the new support's region (a
    foot turned out): where no point of that segment is both within the limits and inside the
    region, the limits win, and this says so (measured: 23 of 3000 random legal 0.5 s steps,
    none of 0.8 s)."""
    said = (
        f"{step.swing_side.value} landing drawn back to ({step.target.x:.3f}, "
        f"{step.target.y:.3f}) by the free-leg limits"
    )
    lp, spacing = rules.params.landing, rules.params.gait.foot_spacing
    if not is_inside(step.target, step.support, step.swing_side, lp, spacing):
        said += ", outside the landing region: no landing inside it is within the limits on the way"
    return said


def retarget(
    rules: LandingRules, book: LandingBook, step: Step, requested: Pose2D | None, t_now: float, report: Report
) -> tuple[Step, LandingBook]:
    """The step in progress aimed at its commanded landing (new if ``requested``) plus its
    adjustment, clamped to the landing region and held back by the free-leg limits (Sec. 6)."""
    key = rules.key(step.t_begin)
    if requested is not None:
        offset = rules.offset_for(book, key, requested, step.support, step.swing_side)
        book = book.with_commanded(key, requested)
        if offset is not None and offset != book.offset(key):
            book = book.with_offset(key, offset)
    commanded = book.commanded_landing(key) or step.target
    if requested is None and book.offset(key) is None:
        return step, book
    pose, message = rules.clamp(shifted(commanded, book.offset(key)), step.support, step.swing_side)
    if message is not None:
        book = report_once(book, key, EventKind.CLAMPED, message, report)
        book = held_offset(book, key, commanded, pose)
    elif requested is not None and book.offset(key) is not None:  # adjusted inside, the command beyond: said
        said = _beyond(rules, commanded, pose, step.support, step.swing_side)
        if said is not None:
            book = report_once(book, key, EventKind.CLAMPED, said, report)
    new, limited = step.with_target(pose, t_now, rules.limits, rules.resolution)
    if limited and not book.was_reported(key, EventKind.LIMITED):  # worded once
        book = report_once(
            book,
            key,
            EventKind.LIMITED,
            f"{step.swing_side.value} landing held back by the free-leg limits at "
            f"({new.target.x:.3f}, {new.target.y:.3f}, {new.target.yaw:.3f})",
            report,
        )
    return new, book
