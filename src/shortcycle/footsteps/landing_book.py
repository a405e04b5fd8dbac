"""The landing book: what was commanded for each step, what the foot placement adjustment
added, and what was reported. A value: every change returns a new book.

Steps are keyed by the sample index of their start time (``round(t_begin / T)``), which
stays the same from cycle to cycle while the step's timing does (when a touch-down is brought
forward, the records of the steps after it are dropped: :meth:`LandingBook.until`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TypeVar

from shortcycle.footsteps.footstep import Pose2D

V = TypeVar("V")
Pairs = tuple[tuple[int, V], ...]


def _get(pairs: Pairs[V], key: int) -> V | None:
    for k, value in pairs:
        if k == key:
            return value
    return None


def _put(pairs: Pairs[V], key: int, value: V) -> Pairs[V]:
    return (*((k, v) for k, v in pairs if k != key), (key, value))


def _put_all(pairs: Pairs[V], new: Pairs[V]) -> Pairs[V]:
    """``_put`` of every pair of ``new`` (distinct keys), in order."""
    if not new:
        return pairs
    keys = {k for k, _ in new}
    return (*((k, v) for k, v in pairs if k not in keys), *new)


@dataclass(frozen=True)
class LandingBook:
    """Per-step landing records.

    Attributes:
        commanded: Landing the upper layer commanded, world frame.
        offsets: Landing shift (x, y) [m] the foot placement adjustment added, world frame.
        reported: (step key, event kind) pairs already reported (a clamp held over many
            cycles is one event).
    """

    commanded: Pairs[Pose2D] = ()
    offsets: Pairs[tuple[float, float]] = ()
    reported: frozenset[tuple[int, str]] = frozenset()

    def commanded_landing(self, key: int) -> Pose2D | None:
        """The commanded landing of step ``key``, or None."""
        return _get(self.commanded, key)

    def offset(self, key: int) -> tuple[float, float] | None:
        """The adjustment of step ``key`` [m], or None."""
        return _get(self.offsets, key)

    def was_reported(self, key: int, kind: str) -> bool:
        """Whether an event of ``kind`` was reported for step ``key``."""
        return (key, kind) in self.reported

    def with_commanded(self, key: int, pose: Pose2D) -> LandingBook:
        """The book with ``pose`` commanded for step ``key``."""
        return LandingBook(_put(self.commanded, key, pose), self.offsets, self.reported)

    def with_offset(self, key: int, offset: tuple[float, float]) -> LandingBook:
        """The book with the adjustment of step ``key`` set to ``offset`` [m]."""
        return LandingBook(self.commanded, _put(self.offsets, key, offset), self.reported)

    def with_records(self, commanded: Pairs[Pose2D], offsets: Pairs[tuple[float, float]]) -> LandingBook:
        """The book with the landings ``commanded`` and the adjustments ``offsets`` [m] of steps
        set, each step once: as :meth:`with_commanded` and :meth:`with_offset` one after the other."""
        commanded, offsets = _put_all(self.commanded, commanded), _put_all(self.offsets, offsets)
        return LandingBook(commanded, offsets, self.reported)

    def with_offsets(self, offsets: Pairs[tuple[float, float]]) -> LandingBook:
        """The book with the adjustments of ``offsets``."""
        return replace(self, offsets=offsets)

    def added_offset(self, key: int, dx: float, dy: float) -> LandingBook:
        """The book with (dx, dy) [m] added to the adjustment of step ``key``."""
        x, y = self.offset(key) or (0.0, 0.0)
        return self.with_offset(key, (x + dx, y + dy))

    def with_reported(self, key: int, kind: str) -> LandingBook:
        """The book with an event of ``kind`` reported for step ``key``."""
        return replace(self, reported=self.reported | {(key, kind)})

    def until(self, key: int) -> LandingBook:
        """The book without the records of steps that begin at sample ``key`` or later (a step
        before them now ends sooner: they will begin at other times, under other keys)."""
        return LandingBook(
            tuple(p for p in self.commanded if p[0] < key),
            tuple(p for p in self.offsets if p[0] < key),
            frozenset(r for r in self.reported if r[0] < key),
        )

    def pruned(self, first_key: int) -> LandingBook:
        """The book without the records of steps that began before sample ``first_key``."""
        if all(k >= first_key for k, _ in (*self.commanded, *self.offsets)) and all(
            k >= first_key for k, _ in self.reported
        ):
            return self
        return LandingBook(
            tuple(p for p in self.commanded if p[0] >= first_key),
            tuple(p for p in self.offsets if p[0] >= first_key),
            frozenset(r for r in self.reported if r[0] >= first_key),
        )
