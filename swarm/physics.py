"""What the world does to a commanded pair of wheel speeds: saturate, eq. (2), eq. (1).

Shared by the world process and the single-process simulator, which call it with the same
arrays (every robot, in id order), so both integrate identically.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from swarm.config import Config
from swarm.kinematics import integrate, saturate_wheels
from swarm.wheels import wheels_to_unicycle

__all__ = ["step_robots"]

F64 = NDArray[np.float64]


def step_robots(
    poses: F64, w_left: F64, w_right: F64, cfg: Config
) -> tuple[F64, F64, F64]:
    """Poses one dt later; also the applied (u, ω) after the wheel-speed limit."""
    m = cfg.robot
    wl, wr = saturate_wheels(w_left, w_right, m.max_wheel_speed)
    u, omega = wheels_to_unicycle(wl, wr, m.wheel_radius, m.axle_length)
    return integrate(poses, u, omega, cfg.run.dt), u, omega
