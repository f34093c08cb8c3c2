"""Where a run starts: the robots' start poses, in id order (the leaders': swarm.law.paths).

Read by the world and the leader roles and by both sims; no simulator here.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from swarm.config.model import Config

__all__ = ["initial_poses"]

F64 = NDArray[np.float64]


def initial_poses(cfg: Config) -> F64:
    """(N, 3) start poses in robot-id order."""
    by_id = {r.id: r.start for r in cfg.robots}
    return np.array([by_id[i] for i in cfg.robot_ids], dtype=float).reshape(len(by_id), 3)
