"""Where a run starts: the robots' and the virtual leaders' start poses, in id order.

Read by the world and the leader roles and by both sims; no simulator here.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from swarm.config.model import Config

__all__ = ["initial_leaders", "initial_poses"]

F64 = NDArray[np.float64]


def initial_poses(cfg: Config) -> F64:
    """(N, 3) start poses in robot-id order."""
    by_id = {r.id: r.start for r in cfg.robots}
    return np.array([by_id[i] for i in cfg.robot_ids], dtype=float).reshape(len(by_id), 3)


def initial_leaders(cfg: Config) -> tuple[F64, F64, F64]:
    """Start poses (M, 3), u_rlv (M,) and ω_rlv (M,) of the virtual leaders in id order."""
    lvs = sorted(cfg.leaders, key=lambda lv: lv.id)
    poses = np.array([lv.start for lv in lvs], dtype=float).reshape(len(lvs), 3)
    return (poses, np.array([lv.u for lv in lvs], dtype=float),
            np.array([lv.omega for lv in lvs], dtype=float))
