"""A plain-float function applied to each row of a run's arrays: the summary's angle figures.

numpy's SIMD kernels for sin, cos, exp, arctan... differ in the last bit from one CPU to the
next (FACTS), so figures that must be the same on every machine (a sweep's table) take their
transcendental functions from ``math``, one row at a time; a block of rows at a time, so a
long run never becomes one Python list.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

__all__ = ["per_row"]

_ROWS = 100_000
"""Rows converted to Python floats at once."""


def per_row(fn: Callable[..., float], *columns: NDArray[np.float64]) -> NDArray[np.float64]:
    """``fn(*row)`` for each row of the equally long ``columns``."""
    out = np.empty(len(columns[0]))
    for lo in range(0, len(out), _ROWS):
        block = (c[lo : lo + _ROWS].tolist() for c in columns)
        out[lo : lo + _ROWS] = [fn(*row) for row in zip(*block, strict=True)]
    return out
