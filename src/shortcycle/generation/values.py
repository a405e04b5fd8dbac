"""Read-only arrays for the values a cycle hands on."""

from __future__ import annotations

from dataclasses import fields
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
R = TypeVar("R", bound="Refrozen")


def frozen(a: Array) -> Array:
    """``a`` made read-only (the states of the generator are values)."""
    a.setflags(write=False)
    return a


#: The field names of each :class:`Refrozen` class.
_FIELDS: dict[type, tuple[str, ...]] = {}
#: The same, as sets.
_FIELD_SETS: dict[type, frozenset[str]] = {}


def _names(cls: type) -> tuple[str, ...]:
    """The field names of the dataclass ``cls`` (looked up once per class: the cycle makes
    many values)."""
    names = _FIELDS.get(cls)
    if names is None:
        names = _FIELDS[cls] = tuple(f.name for f in fields(cls))
        _FIELD_SETS[cls] = frozenset(names)
    return names


class Refrozen:
    """A dataclass value whose array fields are made read-only when it is made, and again
    when unpickled or copied (pickle restores an object's dict without calling
    ``__init__``)."""

    def __post_init__(self) -> None:
        for name in _names(type(self)):
            value = getattr(self, name)
            if isinstance(value, np.ndarray):
                value.setflags(write=False)

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self.__post_init__()


def assembled(cls: type[R], **values: object) -> R:
    """The :class:`Refrozen` dataclass ``cls`` with the fields ``values`` (every one of them),
    made without its generated ``__init__`` (a frozen dataclass sets each field through
    ``object.__setattr__``: some µs for a value of many arrays, made every cycle): the arrays
    handed over must be read-only already.

    Raises:
        TypeError: ``values`` are not the fields of ``cls``.
    """
    if len(values) != len(_names(cls)) or not values.keys() >= _FIELD_SETS[cls]:
        raise TypeError(f"{cls.__name__} takes the fields {_names(cls)}, got {tuple(values)}")
    made = object.__new__(cls)
    made.__dict__.update(values)
    return made
