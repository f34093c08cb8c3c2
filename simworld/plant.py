"""What the world's tick protocol drives: a :class:`Plant`, simulated or real.

The tick protocol (:mod:`simworld.tick`) owns time, membership, command intake and the
watchdog; a plant owns only the robots' motion. :class:`SimPlant` integrates eq. (1) exactly
(:func:`swarm.physics.step_robots`, the same call as ``swarm sim``). A robot owner replaces it
with a bridge whose ``poses`` reads motion capture and whose ``step`` sends the wheel speeds
and returns once they have been applied for one dt — the keys and messages stay the same.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from swarm.config import Config
from swarm.physics import step_robots
from swarm.starts import initial_poses

__all__ = ["Plant", "SimPlant"]

F64 = NDArray[np.float64]


class Plant(Protocol):
    def poses(self) -> F64:
        """(N, 3) pose (x, y, θ) of every robot now, in the config's robot-id order."""
        ...

    def step(self, wheels: F64) -> None:
        """Hold the wheel speeds (N, 2: ω_left, ω_right, rad/s) for one dt."""
        ...


class SimPlant:
    """The simulated robots: saturation, eq. (2), exact arc integration of eq. (1)."""

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        self._poses = initial_poses(cfg)

    def poses(self) -> F64:
        return self._poses

    def step(self, wheels: F64) -> None:
        self._poses, _, _ = step_robots(self._poses, wheels[:, 0], wheels[:, 1], self.cfg)
