"""Many episodes of one config in one call: the batched form of :class:`swarm.env.SwarmEnv`
for training, arrays in and out.

``BatchEnv(config, n)`` holds ``n`` environments; :meth:`BatchEnv.reset` gives their
observations as one (n, N, D) array, :meth:`BatchEnv.step` takes (n, N, 2) actions and gives
the observations, the rewards (n, N) and whether the episodes are over — the layout a
vectorised learner takes, without PettingZoo's per-agent dictionaries. Each environment is a
:class:`SwarmEnv` stepped as the per-robot form steps it (same observations, same poses to the
bit); what the batch saves is the dictionaries and the calls, not the per-robot tick
(``bench/env_speed.py`` measures both).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from swarm.config.model import Config, load_config
from swarm.env.parallel import SwarmEnv

__all__ = ["BatchEnv"]

F64 = NDArray[np.float64]


class BatchEnv:
    """``n`` :class:`SwarmEnv` of ``config`` (``options`` as theirs), stepped together."""

    def __init__(self, config: Config | str | Path, n: int, **options: Any) -> None:
        cfg = config if isinstance(config, Config) else load_config(Path(config))
        self.envs = [SwarmEnv(cfg, **options) for _ in range(n)]
        self.limits = np.array(self.envs[0].limits)
        self.steps = cfg.steps

    def reset(self, seed: int) -> F64:
        """Episode j from ``reset(seed=seed + j)``: observations (n, N, D)."""
        for j, env in enumerate(self.envs):
            env.reset(seed=seed + j)
        return self._observations()

    def step(self, actions: F64) -> tuple[F64, F64, bool]:
        """One tick of every episode with ``actions`` (n, N, 2) of (u, ω): the observations
        (n, N, D), the rewards (n, N), and whether the episodes are truncated (all at once:
        they share a duration)."""
        rewards = np.empty(actions.shape[:2])
        for j, env in enumerate(self.envs):
            rewards[j] = env.tick(actions[j].tolist())
        return self._observations(), rewards, self.envs[0].robots.tick >= self.steps

    def _observations(self) -> F64:
        return np.array([[env.observe_robot(i) for i in range(len(env.ids))]
                         for env in self.envs])
