"""The simulated robots of a run, tick by tick: their true poses, the wheels' lagged speeds,
and the reading each is told (``[realism]``, :mod:`swarm.law.sensing` and
:mod:`swarm.law.actuation`).

The one stateful plant model, in Python: the world's :class:`simworld.plants.sim.SimPlant` and
``swarm sim --exact`` step it identically; the compiled fast sim runs the same law functions
over the same draws (:mod:`swarm.sim.kernel`). Without realism it is :func:`step_robots` on the
poses, and a reading is the true pose.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from swarm.config.model import Config
from swarm.config.starts import initial_poses
from swarm.law.actuation import slip_draws
from swarm.law.params import LawParams
from swarm.law.physics import step_robots
from swarm.law.sensing import readings, sensed_pose
from swarm.wire.messages import TruePose

__all__ = ["Robots"]

F64 = NDArray[np.float64]


class Robots:
    """Every robot of ``cfg`` in id order, at tick :attr:`tick`, moved by the law ``law``
    (``LawParams.of(cfg)``)."""

    def __init__(self, cfg: Config, law: LawParams) -> None:
        self.cfg, self.law, self.tick = cfg, law, 0
        self.truth = initial_poses(cfg)
        n = len(self.truth)
        self.readings = readings(cfg)
        self.slip = slip_draws(cfg)
        self.lagged = np.zeros((n, 2)) if law.actuation.lags else None
        self.applied = np.zeros((n, 2))
        """(u, ω) applied over the last tick."""
        self._past = np.empty((self.readings.depth, n, 3))
        """The true poses of the last ticks a reading may show, by tick modulo its length."""
        self._past[0] = self.truth

    def sensed(self) -> F64:
        """(N, 3): the pose each robot is told at this tick."""
        r = self.readings
        if not r.senses:
            return self.truth
        k = self.tick
        seen = self._past[r.source[k] % len(self._past)].tolist()
        noise = r.noise[r.frame[k]].tolist()
        return np.array([sensed_pose(*q, *e) for q, e in zip(seen, noise, strict=True)])

    def step(self, w_left: F64, w_right: F64) -> None:
        """Hold the commanded wheel speeds for one dt."""
        slip = self.slip[self.tick] if self.law.actuation.slips else None
        self.truth, u, omega = step_robots(self.truth, w_left, w_right, self.law,
                                           lagged=self.lagged, slip=slip)
        self.applied = np.stack([u, omega], axis=-1)
        self.tick += 1
        self._past[self.tick % len(self._past)] = self.truth

    def true_poses(self) -> list[TruePose]:
        """What the world logs of this tick with ``[realism]``: each robot's true pose, the
        (u, ω) that led to it and the tick its reading shows."""
        k, t = self.tick, self.tick * self.cfg.run.dt
        source = int(self.readings.source[k])
        return [TruePose(id=i, tick=k, t=t, x=x, y=y, theta=th, u=u, omega=w, source=source)
                for i, (x, y, th), (u, w) in zip(self.cfg.robot_ids, self.truth.tolist(),
                                                 self.applied.tolist(), strict=True)]
