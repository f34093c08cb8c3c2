"""Unicycle kinematics, eq. (1), and the wheels' saturation (eq. (2) is :mod:`swarm.wheels`).

Convention of eq. (1): the heading vector is R(θ) = [-sin θ, cos θ], θ = 0 along +y.
Lengths in the config's unit, angles in rad, wheel speeds in rad/s.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["integrate", "saturate_wheels"]

F64 = NDArray[np.float64]


def saturate_wheels(w_left: ArrayLike, w_right: ArrayLike, limit: float) -> tuple[F64, F64]:
    """Each wheel clipped to [-limit, limit], as a motor saturates.

    Clipping is monotone, so the sign of u (∝ ω_e - ω_d) is kept: the formation law still
    only moves a robot down the potential.
    """
    return (
        np.clip(np.asarray(w_left, dtype=float), -limit, limit),
        np.clip(np.asarray(w_right, dtype=float), -limit, limit),
    )


def integrate(poses: ArrayLike, u: ArrayLike, omega: ArrayLike, dt: float) -> F64:
    """Eq. (1) integrated exactly over dt for (u, ω) held constant (zero-order hold).

    The robot moves on an arc: with θ_m = θ + ωdt/2 and the chord factor
    s = sin(ωdt/2)/(ωdt/2) (1 at ω = 0), Δx = -u dt s sin θ_m, Δy = u dt s cos θ_m,
    Δθ = ω dt. ``poses`` is (n, 3) of (x, y, θ); θ is not wrapped.
    """
    q = np.asarray(poses, dtype=float)
    u, omega = np.asarray(u, dtype=float), np.asarray(omega, dtype=float)
    half = omega * dt / 2
    chord = u * dt * np.sinc(half / np.pi)
    theta_m = q[..., 2] + half
    out = np.empty_like(q)
    out[..., 0] = q[..., 0] - chord * np.sin(theta_m)
    out[..., 1] = q[..., 1] + chord * np.cos(theta_m)
    out[..., 2] = q[..., 2] + omega * dt
    return out
