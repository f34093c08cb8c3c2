"""A role that is not in the registry: a "hardware bridge" standing in for the world.

It is what a robot owner writes: a :class:`simworld.plants.base.Plant` (here robots that move by
an explicit Euler step of eq. (1), so its motion is distinguishable from the simulated
world's exact arcs) and a ``python -m`` entry that runs it under the world's tick protocol.
With one registry entry — ``RoleSpec("bridge", "tests.simworld.bridge", clock=True,
rights="world", arguments=clock_arguments)`` in place of the world's: it drives the run, takes
a clock's arguments, and may publish the states and the clock (``bus.access.PROFILES``) —
``swarm up`` runs the swarm on it.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from bus.args import role_main
from bus.role import Role
from simworld.world import add_clock_arguments, run_clock
from swarm.config.model import Config
from swarm.config.starts import initial_poses
from swarm.law.params import Body
from swarm.law.physics import applied_over

__all__ = ["EulerPlant", "main"]


class EulerPlant:
    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        self._poses = initial_poses(cfg)

    def poses(self) -> NDArray[np.float64]:
        return self._poses

    def step(self, wheels: NDArray[np.float64]) -> None:
        dt = self.cfg.run.dt
        u, omega = applied_over(wheels[:, 0], wheels[:, 1], Body.of(self.cfg))
        th = self._poses[:, 2]
        self._poses = self._poses + dt * np.column_stack(
            [-u * np.sin(th), u * np.cos(th), omega])


def _run(role: Role, args: argparse.Namespace) -> int:
    return run_clock(role, args, EulerPlant(role.cfg))


def main(argv: Sequence[str] | None = None) -> int:
    return role_main("bridge", _run, argv, add_arguments=add_clock_arguments,
                     description="a stand-in for the world: Euler-stepped robots")
