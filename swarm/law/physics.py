"""What the world does to a commanded pair of wheel speeds: the wheels' actuation
(:mod:`swarm.law.actuation`: saturation, and the ``[realism]`` terms), eq. (2), eq. (1).

:func:`robot_step` (and :func:`wheel_step` within it) is the one spelling, for one robot in
floats: the world process (through :func:`step_robots`), ``swarm sim --exact`` and the
compiled fast sim all call it, with the body and the actuation of one
:class:`swarm.law.params.LawParams`, so all integrate identically.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from swarm.law.actuation import actuate
from swarm.law.kinematics import arc, saturate
from swarm.law.params import Actuation, Body, LawParams
from swarm.law.wheels import wheels_to_unicycle

__all__ = ["applied", "applied_over", "robot_step", "step_robots", "wheel_step"]

F64 = NDArray[np.float64]


def applied(w_left: float, w_right: float, b: Body) -> tuple[float, float]:
    """The (u, ω) a wheel command makes: each wheel saturated at the limit, then eq. (2).
    The one spelling of it: the world's step (:func:`wheel_step`), the ROS 2 plant's
    velocity command, a run's u and ω read from its commands, the rosbag export's cmd_vel."""
    return wheels_to_unicycle(saturate(w_left, b.max_wheel_speed),
                              saturate(w_right, b.max_wheel_speed), b.r, b.L)


def applied_over(w_left: F64, w_right: F64, b: Body) -> tuple[F64, F64]:
    """:func:`applied` element by element, over arrays of one shape (NaN stays NaN)."""
    shape = np.shape(w_left)
    pairs = [applied(wl, wr, b) for wl, wr in zip(np.ravel(w_left).tolist(),
                                                 np.ravel(w_right).tolist(), strict=True)]
    out = np.array(pairs, dtype=float).reshape(*shape, 2)
    return out[..., 0], out[..., 1]


def wheel_step(x: float, y: float, th: float, w_left: float, w_right: float, b: Body
               ) -> tuple[float, float, float, float, float]:
    """One robot one dt later, holding the wheel speeds: saturation, eq. (2), the exact arc
    of eq. (1). Returns (x, y, θ, u, ω) with the (u, ω) applied."""
    u, omega = applied(w_left, w_right, b)
    x, y, th = arc(x, y, th, u, omega, b.dt)
    return x, y, th, u, omega


def robot_step(x: float, y: float, th: float, c_left: float, c_right: float,
               lag_left: float, lag_right: float, s_left: float, s_right: float, b: Body,
               a: Actuation) -> tuple[float, float, float, float, float, float, float]:
    """One robot one dt later from its commanded wheel speeds: each wheel through
    :func:`swarm.law.actuation.actuate` (from its lagged speed and slip draw), then
    :func:`wheel_step`. Returns (x, y, θ, u, ω, the wheels' lagged speeds at the tick's end)."""
    end_l, ground_l = actuate(c_left, lag_left, s_left, b.max_wheel_speed, a)
    end_r, ground_r = actuate(c_right, lag_right, s_right, b.max_wheel_speed, a)
    x, y, th, u, omega = wheel_step(x, y, th, ground_l, ground_r, b)
    return x, y, th, u, omega, end_l, end_r


def step_robots(poses: F64, w_left: F64, w_right: F64, law: LawParams, *,
                lagged: F64 | None = None, slip: F64 | None = None) -> tuple[F64, F64, F64]:
    """:func:`robot_step` for every robot: poses one dt later and the applied (u, ω).

    ``lagged`` (N, 2), the wheels' lagged speeds, is advanced in place; ``slip`` (N, 2) is
    this tick's slip draws (both only with a ``law.actuation`` that lags or slips)."""
    b, actuation = law.body, law.actuation
    out = np.empty((len(poses), 5))
    for a, (x, y, th) in enumerate(np.asarray(poses, dtype=float).tolist()):
        lag_l, lag_r = (0.0, 0.0) if lagged is None else lagged[a].tolist()
        s_l, s_r = (0.0, 0.0) if slip is None else slip[a].tolist()
        step = robot_step(x, y, th, float(w_left[a]), float(w_right[a]), lag_l, lag_r, s_l,
                          s_r, b, actuation)
        out[a] = step[:5]
        if lagged is not None:
            lagged[a] = step[5:]
    return np.ascontiguousarray(out[:, :3]), out[:, 3], out[:, 4]
