"""The simulated robots as a plant: :class:`swarm.sim.robots.Robots`, the same model as
``swarm sim`` (exact arcs of eq. (1), eq. (2), and the config's ``[realism]``)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from swarm.config.model import Config
from swarm.law.params import LawParams
from swarm.sim.robots import Robots
from swarm.wire.messages import TruePose

__all__ = ["SimPlant"]

F64 = NDArray[np.float64]


class SimPlant:
    """The simulated robots: actuation, eq. (2), exact arc integration of eq. (1), and the
    readings of ``[realism]``."""

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        self.robots = Robots(cfg, LawParams.of(cfg))

    def poses(self) -> F64:
        """Every robot's reading now."""
        return self.robots.sensed()

    def step(self, wheels: F64) -> None:
        """One dt of the wheel speeds."""
        self.robots.step(wheels[:, 0], wheels[:, 1])

    def truth(self) -> list[TruePose]:
        """What the world logs of the robots now besides what they are told, with
        ``[realism]``: their true poses (a real robot's truth is its reading)."""
        return self.robots.true_poses()
