"""The arrays handed to the compiled kernels (numba): one array type for each, so that each
kernel is compiled once (numba compiles read-only, non-contiguous and other-dtype arrays
apart)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray


def plain(a: Any, dtype: type = np.float64) -> NDArray[Any]:
    """``a`` as a C-contiguous, writable array of ``dtype``: ``a`` itself if it is a plain
    ndarray of that kind (checked in 0.2 us, where ``np.require`` takes 1 us), otherwise what
    ``np.require`` makes of it (a copy where it is not one)."""
    if type(a) is np.ndarray and a.dtype == dtype:
        flags = a.flags
        if flags.c_contiguous and flags.writeable:
            return a
    return np.require(a, dtype=dtype, requirements=("C", "W"))
