"""What designing the timeline remembers from cycle to cycle.

Every 20 ms the timeline is designed again over the next 2.3 s (spec Sec. 3 (b)) from
the same commands and the same feet: the steps ahead come out the same, cycle after
cycle, until a command, a landing adjustment or the step in progress changes them.
These memos hold what was designed, keyed on everything it depends on, so that it is
designed once. They are exact: a result never depends on what they hold, only on its
key (a state pickled and restored in a fresh process generates the same bits). They belong
to a generator's setup, which one thread at a time generates with (a lookahead is extended
in place).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Generic, TypeVar

from shortcycle.footsteps.footstep import Pose2D, Side
from shortcycle.footsteps.step import Step
from shortcycle.references.timeline import Rest

K = TypeVar("K")
V = TypeVar("V")

#: Entries a memo holds at the most before it starts afresh (a walk designs about ten
#: steps ahead, and a few chains of them).
MEMO_SIZE = 256


class Memo(Generic[K, V]):
    """A bounded dictionary: when full, it is emptied before the next entry."""

    def __init__(self, size: int = MEMO_SIZE) -> None:
        self.size = size
        self.entries: dict[K, V] = {}

    def get(self, key: K) -> V | None:
        """The value of ``key``, or None."""
        return self.entries.get(key)

    def put(self, key: K, value: V) -> V:
        """Remember ``value`` for ``key``; returns it."""
        if len(self.entries) >= self.size:
            self.entries.clear()
        self.entries[key] = value
        return value

    def clear(self) -> None:
        """Forget everything."""
        self.entries.clear()

    def __len__(self) -> int:
        return len(self.entries)


@dataclass(frozen=True)
class PlannedStep:
    """A footstep turned into the step the timeline takes, and what that did.

    Attributes:
        step: The step, within the landing region and the free-leg limits.
        key: Its key in the landing book.
        commanded: The landing its footstep asked for (recorded in the book).
        held: The adjustment kept inside the landing region (anti-windup), to record in the
            book, or None to leave the book's adjustment as it is.
        note: Clamp and limit messages, reported when the step begins, or None.
    """

    step: Step
    key: int
    commanded: Pose2D
    held: tuple[float, float] | None
    note: str | None


@dataclass
class Lookahead:
    """The steps a timeline takes after its committed items, as far as designed so far.

    The steps follow each other from where the committed items end: step ``i + 1`` is
    designed from the feet after step ``i``. Extending the list never changes what is in
    it, so the timeline up to any time is a prefix of it; ``end`` holds what follows the
    last step once the commands have no more (a stop period and standing, or standing).

    Attributes:
        steps: The steps designed so far, in order.
        clamped: Per step, whether the velocity planner clamped its footstep to the stride limits.
        end: The items after the last step, or None while the commands may give more.
        feet, last_swing, walking, t: Where the next step starts: the feet, the foot that
            swung last, whether the robot walks, the time [s].
        held: Objects whose identity is part of the key (kept alive with it).
    """

    steps: list[PlannedStep]
    clamped: list[bool]
    end: tuple[Rest, ...] | None
    feet: dict[Side, Pose2D]
    last_swing: Side | None
    walking: bool
    t: float
    held: tuple[object, ...] = ()


@dataclass(frozen=True)
class DesignMemo:
    """The memos of the timeline design.

    Attributes:
        limited: Steps designed before their swing, within the free-leg limits, and the
            message if they had to be drawn back, by their design.
        planned: Steps planned from a footstep, by the footstep and where it starts.
        lookahead: Steps ahead of the committed items, by where they start and the
            commands that give them.
    """

    limited: Memo[tuple[object, ...], tuple[Step, str | None]] = field(default_factory=Memo)
    planned: Memo[tuple[object, ...], PlannedStep] = field(default_factory=Memo)
    lookahead: Memo[tuple[object, ...], Lookahead] = field(default_factory=Memo)

    def clear(self) -> None:
        """Forget everything."""
        self.limited.clear()
        self.planned.clear()
        self.lookahead.clear()
