"""Errors raised by shortcycle.

Every error of the package derives from :class:`ShortcycleError`, so a caller
can catch them all at once, and also from the built-in class it stands for
(ValueError, RuntimeError), so that code catching those keeps working. Input
errors name the offending field.
"""

from __future__ import annotations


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
