"""Unicycle kinematics, eq. (1), and the wheels' saturation (eq. (2) is :mod:`swarm.law.wheels`).

The one spelling of eq. (1): :func:`arc`, one robot in Python floats with ``math``'s sine and
cosine (the C library's, the same on every CPU's vector extensions), which the world, the
leader, both sims and the compiled fast sim (:mod:`swarm.sim.kernel`) all call.
Convention of eq. (1): the heading vector is R(θ) = [-sin θ, cos θ], θ = 0 along +y.
Lengths in the config's unit, angles in rad, wheel speeds in rad/s.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from swarm.law.wheels import saturate

__all__ = ["arc", "integrate", "saturate"]

F64 = NDArray[np.float64]




def arc(x: float, y: float, th: float, u: float, omega: float, dt: float
        ) -> tuple[float, float, float]:
    """Eq. (1) integrated exactly over dt for (u, ω) held constant (zero-order hold).

    The robot moves on an arc: with θ_m = θ + ωdt/2 and the chord factor
    sin(ωdt/2)/(ωdt/2) (1 at ω = 0), Δx = -u dt s sin θ_m, Δy = u dt s cos θ_m, Δθ = ω dt.
    θ is not wrapped.
    """
    half = omega * dt / 2
    chord = u * dt if half == 0.0 else u * dt * (math.sin(half) / half)
    theta_m = th + half
    return x - chord * math.sin(theta_m), y + chord * math.cos(theta_m), th + omega * dt


def integrate(poses: ArrayLike, u: ArrayLike, omega: ArrayLike, dt: float) -> F64:
    """:func:`arc` for every row of ``poses`` (n, 3) of (x, y, θ), with (u, ω) per row."""
    q = np.asarray(poses, dtype=float)
    us = np.broadcast_to(np.asarray(u, dtype=float), q.shape[:-1])
    ws = np.broadcast_to(np.asarray(omega, dtype=float), q.shape[:-1])
    out = np.empty_like(q)
    for idx in np.ndindex(q.shape[:-1]):
        x, y, th = q[idx].tolist()
        out[idx] = arc(x, y, th, float(us[idx]), float(ws[idx]), dt)
    return out
