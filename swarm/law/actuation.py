"""Actuation realism (``[realism]`` wheel_quantum, wheel_lag, slip): what a wheel does with a
commanded speed, before eq. (2) turns the wheels' speeds into (u, ω) for eq. (1).

:func:`actuate` is the one spelling, one wheel in plain floats (the world, ``swarm sim
--exact`` and the compiled fast sim call it through :func:`swarm.law.physics.robot_step`). With
every term off it returns the saturated command itself, so the realism-free run is today's
to the bit. Its terms are :class:`swarm.law.params.Actuation`, computed once from the config.
Slip draws come from their own stream of ``run.seed`` (:func:`slip_draws`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from swarm.config.model import Config
from swarm.law.kinematics import saturate
from swarm.law.params import Actuation

__all__ = ["actuate", "slip_draws", "zigzag"]

F64 = NDArray[np.float64]

SLIP_STREAM = 3
"""The slip draws' stream of ``run.seed`` (the sensing noise has 1 and 2)."""


def actuate(c: float, lagged: float, s: float, limit: float, a: Actuation
            ) -> tuple[float, float]:
    """One wheel over one tick for the command ``c``: (its speed at the tick's end, the
    ground speed it drives eq. (2) with over the tick).

    The command is saturated to ``limit`` (the motor's), rounded to a multiple of the
    quantum, then the first-order lag τ ẇ = c_q - w from ``lagged`` (its speed at the tick's
    start) with c_q held over the tick, exactly: w(dt) = c_q + (w(0) - c_q) e^{-dt/τ}, mean
    c_q + (w(0) - c_q) τ/dt (1 - e^{-dt/τ}), the mean being what moves the robot; slip
    loses the fraction ``s`` of it.
    """
    w = saturate(c, limit)
    if a.quantum > 0.0:
        w = math.floor(w / a.quantum + 0.5) * a.quantum
    end, ground = w, w
    if a.lags:
        end = w + (lagged - w) * a.keep
        ground = w + (lagged - w) * a.mean
    if a.slips:
        ground = ground * (1.0 - s)
    return end, ground


def zigzag(seed: int) -> int:
    """``run.seed`` (any integer) as the non-negative integer a numpy SeedSequence takes."""
    return 2 * seed if seed >= 0 else -2 * seed - 1


def slip_draws(cfg: Config) -> F64:
    """(steps, N, 2): the fraction each wheel loses in each tick, uniform in [0, slip]
    (zeros of shape (0, N, 2) when nothing slips)."""
    n, r = len(cfg.robots), cfg.realism
    if r.slip <= 0:
        return np.zeros((0, n, 2))
    rng = np.random.default_rng([zigzag(cfg.run.seed), SLIP_STREAM])
    return r.slip * rng.random((cfg.steps, n, 2))
