"""What the world does to a commanded pair of wheel speeds: saturate, eq. (2), eq. (1).

:func:`wheel_step` is the one spelling, for one robot in floats: the world process (through
:func:`step_robots`), ``swarm sim --exact`` and the compiled fast sim all call it, so all
integrate identically.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from swarm.config import Config
from swarm.kinematics import arc, saturate
from swarm.wheels import wheels_to_unicycle

__all__ = ["Body", "body", "step_robots", "wheel_step"]

F64 = NDArray[np.float64]


class Body(NamedTuple):
    """A robot's wheel radius r, axle length L and wheel-speed limit, and the tick dt."""

    r: float
    L: float
    max_wheel_speed: float
    dt: float


def body(cfg: Config) -> Body:
    """:class:`Body` of a config."""
    m = cfg.robot
    return Body(m.wheel_radius, m.axle_length, m.max_wheel_speed, cfg.run.dt)


def wheel_step(x: float, y: float, th: float, w_left: float, w_right: float, b: Body
               ) -> tuple[float, float, float, float, float]:
    """One robot one dt later, holding the wheel speeds: saturation, eq. (2), the exact arc
    of eq. (1). Returns (x, y, θ, u, ω) with the (u, ω) applied."""
    wl = saturate(w_left, b.max_wheel_speed)
    wr = saturate(w_right, b.max_wheel_speed)
    u, omega = wheels_to_unicycle(wl, wr, b.r, b.L)
    x, y, th = arc(x, y, th, u, omega, b.dt)
    return x, y, th, u, omega


def step_robots(
    poses: F64, w_left: F64, w_right: F64, cfg: Config
) -> tuple[F64, F64, F64]:
    """:func:`wheel_step` for every robot: poses one dt later and the applied (u, ω)."""
    b = body(cfg)
    out = np.empty((len(poses), 5))
    for a, (x, y, th) in enumerate(np.asarray(poses, dtype=float).tolist()):
        out[a] = wheel_step(x, y, th, float(w_left[a]), float(w_right[a]), b)
    return np.ascontiguousarray(out[:, :3]), out[:, 3], out[:, 4]
