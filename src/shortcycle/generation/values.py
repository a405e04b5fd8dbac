"""Read-only arrays for the values a cycle hands on."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def frozen(a: Array) -> Array:
    """``a`` made read-only (the states of the generator are values)."""
    a.setflags(write=False)
    return a


class Refrozen:
    """A value whose arrays are made read-only in ``__post_init__``, again when unpickled or
    copied (pickle restores an object's dict without calling ``__init__``)."""

    def __post_init__(self) -> None:  # overridden
        pass

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self.__post_init__()
