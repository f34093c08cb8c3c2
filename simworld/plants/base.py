"""The one interface the world's tick protocol drives: a :class:`Plant`, simulated or real.

The tick protocol (:mod:`simworld.tick`) owns time, membership, command intake and the
watchdog; a plant owns only the robots' motion. A robot owner replaces the simulated plant
with a bridge whose ``poses`` reads motion capture and whose ``step`` sends the wheel speeds
and returns once they have been applied for one dt — the keys and messages stay the same.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import NDArray

__all__ = ["Plant"]

F64 = NDArray[np.float64]


class Plant(Protocol):
    """What the world steps: every robot's pose as it is told, and one dt of wheel speeds."""

    def poses(self) -> F64:
        """(N, 3) pose (x, y, θ) of every robot now as it is told, in the config's robot-id
        order."""
        ...

    def step(self, wheels: F64) -> None:
        """Hold the wheel speeds (N, 2: ω_left, ω_right, rad/s) for one dt."""
        ...
