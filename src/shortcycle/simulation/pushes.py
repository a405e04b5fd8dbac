"""Pushes on the torso while walking (``--push T:IMPULSE:DIRECTION_DEG[:DURATION_S]``): at
time ``T`` [s] a force of ``IMPULSE / DURATION`` [N] for ``DURATION`` [s] (0.1 s by
default) on the torso, about 1 m above the floor, in the world frame direction
``DIRECTION_DEG`` (0 = +x, 90 = +y)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from shortcycle.exceptions import InputError, shown
from shortcycle.parameters import MAX_IMPULSE

Array = NDArray[np.float64]

#: The default duration of a push [s].
DURATION = 0.1


@dataclass(frozen=True)
class Push:
    """A push: start ``t`` [s], ``impulse`` [N s], ``direction`` [deg] in the world frame
    (0 = +x, 90 = +y), ``duration`` [s]."""

    t: float
    impulse: float
    direction: float
    duration: float = DURATION

    @property
    def force(self) -> Array:
        """The force while it lasts [N], world frame."""
        a = math.radians(self.direction)
        return self.impulse / self.duration * np.array([math.cos(a), math.sin(a), 0.0])


def parse_push(text: str) -> Push:
    """The push of ``T:IMPULSE:DIRECTION_DEG[:DURATION_S]``.

    Raises:
        InputError: naming ``--push`` and what is wrong.
    """
    parts = text.split(":")
    if len(parts) not in (3, 4):
        raise InputError("--push", f"must be T:IMPULSE:DIRECTION_DEG[:DURATION_S], got {text!r}")
    names = ("time", "impulse", "direction", "duration")
    values = []
    for name, part in zip(names, parts, strict=False):
        try:
            value = float(part)
        except ValueError:
            raise InputError("--push", f"its {name} must be a number, got {part!r} in {text!r}") from None
        if not math.isfinite(value):
            raise InputError("--push", f"its {name} must be finite, got {part!r} in {text!r}")
        values.append(value)
    push = Push(*values)
    if push.t < 0.0:
        raise InputError("--push", f"its time must not be negative, got {shown(push.t)} s")
    if not 0.0 <= push.impulse <= MAX_IMPULSE:
        raise InputError(
            "--push", f"its impulse must be in [0, {MAX_IMPULSE:g}] N s, got {shown(push.impulse)}"
        )
    if not 0.001 <= push.duration <= 10.0:
        raise InputError("--push", f"its duration must be in [0.001, 10] s, got {shown(push.duration)}")
    if abs(push.duration * 1e3 - round(push.duration * 1e3)) > 1e-6:  # the loop's periods
        raise InputError("--push", f"its duration must be a whole number of ms, got {shown(push.duration)} s")
    if not -360.0 <= push.direction <= 360.0:
        raise InputError(
            "--push", f"its direction must be in [-360, 360] degrees, got {shown(push.direction)}"
        )
    return push


def after_the_end(pushes: tuple[Push, ...], name: str, duration: float) -> str | None:
    """What is wrong with ``pushes`` on the scenario ``name`` of ``duration`` [s]: the first
    that comes after its end (a run would never feel it) or lasts beyond it (a run would
    feel only part of its impulse), or None."""
    for push in pushes:
        if push.t >= duration:
            return f"comes at {push.t:g} s, after the scenario {name} ends ({duration:g} s)"
        if push.t + push.duration > duration + 1e-9:
            return (
                f"at {push.t:g} s lasts {push.duration:g} s, beyond the end of the scenario {name} "
                f"({duration:g} s): only part of its impulse would act"
            )
    return None


#: How far apart two times are the same instant [s] (a simulator's clock adds its period
#: up in floating point: 1 ms a thousand times is not 1 s exactly).
SAME_INSTANT = 1e-9


def acting(t: float, start: float, duration: float) -> bool:
    """Whether a push from ``start`` over ``duration`` [s] acts at ``t`` [s]: ``start <= t <
    start + duration`` to :data:`SAME_INSTANT`. The closed loop asks at the end of each 1 ms
    period, so a push acts in the periods ending from ``start`` on, ``duration`` / 1 ms of
    them whatever the sum of periods the simulator's clock holds (by floating point, 99 or 101
    of them at some times before)."""
    return start - SAME_INSTANT <= t < start + duration - SAME_INSTANT


def push_profile(pushes: tuple[Push, ...]):
    """The force on the torso [N], world frame, as a function of time [s]: the sum of the
    pushes acting then (:func:`acting`)."""

    def profile(t: float) -> Array:
        total = np.zeros(3)
        for p in pushes:
            if acting(t, p.t, p.duration):
                total = total + p.force
        return total

    return profile
