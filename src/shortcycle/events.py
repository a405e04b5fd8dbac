"""What the generator reports: one kind of event per thing that can happen to a command."""

from __future__ import annotations

import contextlib
import enum
import logging
from collections.abc import Iterator
from dataclasses import dataclass


class EventKind(enum.StrEnum):
    """The kinds of :class:`GeneratorEvent` (their values appear in logs and ``summary.json``)."""

    #: A command was malformed and refused; the last good command stays in force.
    REFUSED = "refused"
    #: A landing was moved into the landing region (or its command lay beyond it and the foot
    #: placement adjustment brought it inside), or a velocity command to the stride limits.
    CLAMPED = "clamped"
    #: The free-leg limits held a landing change of the step in the air back.
    LIMITED = "limited"
    #: A landing change of the step in the air came after ``te``; it lands where planned.
    LATE_LANDING_CHANGE = "late-landing-change"
    #: The foot placement adjustment (eqs. 16-20) moved a landing.
    ADJUSTED = "adjusted"
    #: In real time, the cycle's deadline left no time for the adjustment to generate again.
    TRIES_CUT = "tries-cut"
    #: The step timing adjustment brought a touch-down forward or quickened the next steps.
    QUICKENED = "quickened"
    #: A leg pose was out of reach or at a joint limit and was clamped.
    UNREACHABLE = "unreachable"
    #: A generation failed or was late; the previous cycle's plan went on.
    CONTINUED = "continued"
    #: A generation raised an error (the state it started from is kept).
    FAILED = "failed"


@dataclass(frozen=True)
class GeneratorEvent:
    """Something the generator reports.

    Attributes:
        t: Time of the cycle [s].
        kind: What kind of event.
        message: What happened, in words.
    """

    t: float
    kind: EventKind
    message: str


@contextlib.contextmanager
def unprinted() -> Iterator[None]:
    """Within it, the generator's event lines are not printed (the ``shortcycle`` logger
    passes errors only): where they are counted instead, or many runs' would interleave."""
    log = logging.getLogger("shortcycle")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        yield
    finally:
        log.setLevel(level)
