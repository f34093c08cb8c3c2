"""What the world's tick protocol drives: a :class:`Plant`, simulated or real.

The tick protocol (:mod:`simworld.tick`) owns time, membership, command intake and the
watchdog; a plant owns only the robots' motion. :class:`SimPlant` is the simulated robots
(:class:`swarm.sim.robots.Robots`, the same model as ``swarm sim``: exact arcs of eq. (1), and the
config's ``[realism]``). A robot owner replaces it with a bridge whose ``poses`` reads motion
capture and whose ``step`` sends the wheel speeds and returns once they have been applied for
one dt — the keys and messages stay the same.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from swarm.config.model import Config
from swarm.law.params import LawParams
from swarm.sim.robots import Robots
from swarm.wire.messages import TruePose

__all__ = ["Plant", "SimPlant"]

F64 = NDArray[np.float64]


class Plant(Protocol):
    def poses(self) -> F64:
        """(N, 3) pose (x, y, θ) of every robot now as it is told, in the config's robot-id
        order."""
        ...

    def step(self, wheels: F64) -> None:
        """Hold the wheel speeds (N, 2: ω_left, ω_right, rad/s) for one dt."""
        ...


class SimPlant:
    """The simulated robots: actuation, eq. (2), exact arc integration of eq. (1), and the
    readings of ``[realism]``."""

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        self.robots = Robots(cfg, LawParams.of(cfg))

    def poses(self) -> F64:
        return self.robots.sensed()

    def step(self, wheels: F64) -> None:
        self.robots.step(wheels[:, 0], wheels[:, 1])

    def truth(self) -> list[TruePose]:
        """What the world logs of the robots now besides what they are told, with
        ``[realism]``: their true poses (a real robot's truth is its reading)."""
        return self.robots.true_poses()
