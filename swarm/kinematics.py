"""Unicycle kinematics, eq. (1), and the wheel transform, eq. (2).

Convention of eq. (1): the heading vector is R(θ) = [-sin θ, cos θ], θ = 0 along +y.
Lengths in the config's unit, angles in rad, wheel speeds in rad/s.
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["integrate", "saturate_wheels", "unicycle_to_wheels", "wheels_to_unicycle"]

F64 = NDArray[np.float64]
FloatOrArray = TypeVar("FloatOrArray", float, F64)


def wheels_to_unicycle(
    w_left: ArrayLike, w_right: ArrayLike, r: float, L: float
) -> tuple[F64, F64]:
    """Eq. (2): (u, ω) = (r/2 (ω_e - ω_d), -r/L (ω_e + ω_d)), left and right wheel speeds."""
    wl, wr = np.asarray(w_left, dtype=float), np.asarray(w_right, dtype=float)
    return r / 2 * (wl - wr), -r / L * (wl + wr)


def unicycle_to_wheels(u: FloatOrArray, omega: FloatOrArray, r: float, L: float
                       ) -> tuple[FloatOrArray, FloatOrArray]:
    """The inverse of eq. (2): ω_e = (u - Lω/2)/r, ω_d = (-u - Lω/2)/r.

    Python floats in, floats out (an agent's one command: no numpy scalars to build);
    float64 arrays in, arrays out: the same operations in the same order either way."""
    half_turn = L * omega / 2
    return (u - half_turn) / r, (-u - half_turn) / r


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
