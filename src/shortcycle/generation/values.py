"""Read-only arrays for the values a cycle hands on."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def frozen(a: Array) -> Array:
    """``a`` made read-only (the states of the generator are values)."""
    a.setflags(write=False)
    return a


#: The field names of each :class:`Refrozen` class.
_FIELDS: dict[type, tuple[str, ...]] = {}


class Refrozen:
    """A dataclass value whose array fields are made read-only when it is made, and again
    when unpickled or copied (pickle restores an object's dict without calling
    ``__init__``)."""

    def __post_init__(self) -> None:
        names = _FIELDS.get(type(self))
        if names is None:  # once per class: the cycle makes many of these
            names = _FIELDS[type(self)] = tuple(f.name for f in fields(self))  # type: ignore[arg-type]
        for name in names:
            value = getattr(self, name)
            if isinstance(value, np.ndarray):
                value.setflags(write=False)

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self.__post_init__()
