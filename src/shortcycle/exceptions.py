"""Errors raised by shortcycle.

Every error of the package derives from :class:`ShortcycleError`, so a caller
can catch them all at once, and also from the built-in class it stands for
(ValueError, RuntimeError), so that code catching those keeps working. Input
errors name the offending field.
"""

from __future__ import annotations


def shown(value: float) -> str:
    """``value`` for a message: as ``:g`` writes it where that reads back as the value, else
    in full (``5.00000000001`` outside [0.05, 5] must not read "got 5")."""
    if float(value).is_integer() and abs(value) < 1e16:
        return str(int(value))
    text = f"{value:g}"
    return text if float(text) == value else repr(float(value))


class ShortcycleError(Exception):
    """Base class of every error raised by shortcycle."""


class InputError(ShortcycleError, ValueError):
    """A command, scenario or parameter is malformed.

    Attributes:
        field: Dotted name of the offending field, e.g. ``"command[3].steps[0].x"``.
        problem: What is wrong with it, in words.
    """

    def __init__(self, field: str, problem: str) -> None:
        self.field = field
        self.problem = problem
        super().__init__(f"{field}: {problem}")

    def __reduce__(self) -> tuple[type[InputError], tuple[str, str]]:
        """Pickled with its field and problem (a campaign's worker process sends it back)."""
        return type(self), (self.field, self.problem)


class CommandError(InputError):
    """An upper-layer command was refused; the generator keeps the last good one."""


class ScenarioError(InputError):
    """A scenario (built-in name or TOML file) is malformed."""


class OutputError(InputError):
    """An output folder cannot be created or written in (the field is the option naming it)."""


class GainTableRangeError(ShortcycleError, ValueError):
    """A CoM height outside the precomputed gain table was looked up."""


class GenerationError(ShortcycleError, RuntimeError):
    """A generation cycle could not produce a finite pattern (the state it started from is kept)."""
