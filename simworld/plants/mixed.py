"""Virtual robots beside real ones: the config's simulated robots and its ROS 2 robots as one
:class:`simworld.plants.base.Plant`.

Each robot is driven by its ``[[robots]] plant`` (default ``[plant] kind``). The virtual ones
are a :class:`simworld.plants.sim.SimPlant` of the config restricted to them (eq. (1) by exact
arcs, eq. (2), and ``[realism]``'s sensing and actuation terms, which apply to them only);
the real ones are a :class:`simworld.plants.ros2.Ros2Plant`. The world's realtime tick
protocol steps both each dt at the wall clock, so a virtual robot moves one dt of eq. (1) per
dt of wall time, as the real ones do. Agents, leader and recorder see no difference: every
robot's state goes out on the same keys, so real and virtual robots are each other's peers
within R_s.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel

from swarm.config.model import Config
from swarm.config.ros2 import PlantKind
from swarm.wire.messages import EventKind, TruePose

from .ros2 import Ros2Plant
from .sim import SimPlant

__all__ = ["MixedPlant", "virtual_config"]

F64 = NDArray[np.float64]


def virtual_config(cfg: Config) -> Config:
    """``cfg`` with its simulated robots only: what the virtual robots' SimPlant integrates
    (its ``[realism]`` draws are theirs alone). A part of a config, not one to validate (a
    leader may follow a real robot), so pydantic's own unvalidated copy."""
    sim = set(cfg.robot_ids_on(PlantKind.SIM))
    return BaseModel.model_copy(cfg, update={"robots": [rc for rc in cfg.robots if rc.id in sim]})


class MixedPlant:
    """The rows of the config's robots (id order), each from the plant that drives it."""

    def __init__(self, cfg: Config, real: Ros2Plant) -> None:
        self.cfg, self.real = cfg, real
        self.sim = SimPlant(virtual_config(cfg))
        row = {i: k for k, i in enumerate(cfg.robot_ids)}
        self._real_rows = np.array([row[i] for i in real.ids], dtype=np.int64)
        self._sim_rows = np.array([row[i] for i in self.sim.cfg.robot_ids], dtype=np.int64)
        self._poses = np.zeros((len(row), 3))
        self._announced = False
        self.tick = 0

    def _announce(self) -> None:
        """A ``plant`` event per virtual robot (the real ones' come from their plant)."""
        terms = "with [realism]'s plant terms" if self.cfg.realism.plant else "ideal"
        for i in self.sim.cfg.robot_ids:
            self.real.role.event(EventKind.PLANT, 0, 0.0, peer=i, detail=(
                f"sim: virtual robot, integrated by the world at the wall clock (eqs. (1)-(2), "
                f"{terms}), beside {len(self.real.ids)} ROS 2 robots"))

    def poses(self) -> F64:
        """Every robot's pose as it is told: the virtual ones' readings, the real ones'
        newest plausible poses."""
        if not self._announced:
            self._announced = True
            self._announce()
        self._poses[self._real_rows] = self.real.poses()
        self._poses[self._sim_rows] = self.sim.poses()
        return self._poses

    def step(self, wheels: F64) -> None:
        """The real robots' velocities first (on their way while the others integrate), then
        one dt of the virtual ones."""
        self.real.step(wheels[self._real_rows])
        self.sim.step(wheels[self._sim_rows])
        self.tick += 1

    def truth(self) -> list[TruePose]:
        """With ``[realism]``: the virtual robots' true poses, and the real ones' readings
        (a real robot's truth is its reading) with the (u, ω) they were sent: eq. (2) of their
        wheels, or zero where the ROS 2 plant held them (stale, jumped, gone, restarted)."""
        k, t = self.tick, self.tick * self.cfg.run.dt
        u, omega = self.real.sent[:, 0] / self.cfg.ros2.metres_per_unit, self.real.sent[:, 1]
        real = [TruePose(id=i, tick=k, t=t, x=x, y=y, theta=th, u=float(ui), omega=float(wi),
                         source=k)
                for i, (x, y, th), ui, wi in zip(self.real.ids,
                                                 self._poses[self._real_rows].tolist(),
                                                 u.tolist(), omega.tolist(), strict=True)]
        return sorted([*self.sim.truth(), *real], key=lambda p: p.id)
