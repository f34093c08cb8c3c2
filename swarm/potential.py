"""The saturated potential of §6, eqs. (28)-(29), and its gradient (the field of §3).

Distances are in the config's length unit (cm for the paper configs); J' is in 1/length.
"""

from __future__ import annotations

import functools
import math
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .config import PotentialConfig

__all__ = ["Gradient", "J", "J_prime", "V", "gradient", "lyapunov_W1", "total_potential"]

# How far above the barrier a distance d <= c is evaluated: a huge but finite repulsion,
# never NaN or infinity (the wheel-speed limit bounds what it does). Relative to r_d - c.
_COLLISION_MARGIN = 1e-3


def _coefficients(p: PotentialConfig) -> tuple[float, float]:
    """a_1 and a_2 of eq. (29)."""
    den = p.r_d - 2 * p.c + p.R_s
    return 1.0 / den, (p.R_s - p.c) * (p.r_d - p.c) / den


def J(d: ArrayLike, p: PotentialConfig) -> NDArray[np.float64]:
    """Eq. (29), for c < d; +inf at or below the barrier c."""
    a1, a2 = _coefficients(p)
    s = np.asarray(d, dtype=float) - p.c
    above = s > 0
    s = np.where(above, s, 1.0)  # at or below the barrier: no log of s <= 0 (no warning)
    return np.where(above, np.log(s) + a2 / s - a1 * s, np.inf)


def V(d: ArrayLike, p: PotentialConfig) -> NDArray[np.float64]:
    """Eq. (28): J(d) below R_s, the constant J(R_s) from R_s on (J of min(d, R_s))."""
    return J(np.minimum(np.asarray(d, dtype=float), p.R_s), p)


def _dJ(s: Any, a1: float, a2: float) -> Any:
    """J'(d) of eq. (29) at s = d - c, for a float or an array alike."""
    return 1.0 / s - a2 / (s * s) - a1


def J_prime(d: ArrayLike, p: PotentialConfig) -> NDArray[np.float64]:
    """dV/dd from eqs. (28)-(29): 1/(d-c) - a2/(d-c)^2 - a1 below R_s, 0 from R_s on.

    Zero at d = r_d (the minimum) and at d = R_s (so the saturation is C^1 and a peer
    entering range adds no force). At or below c it is evaluated just above the barrier.
    """
    a1, a2 = _coefficients(p)
    d = np.asarray(d, dtype=float)
    s = np.maximum(d - p.c, _COLLISION_MARGIN * (p.r_d - p.c))
    return np.where(d < p.R_s, _dJ(s, a1, a2), 0.0)


class Gradient(NamedTuple):
    gx: float
    gy: float
    """∇_{r_i} V_i, eq. (4) differentiated: Σ_j J'(d_ij) (r_i - r_j) / d_ij."""
    neighbours: NDArray[np.bool_]
    """Which of the given peers are in N_i (d_ij < R_s)."""
    collision: bool
    """Some peer is at or inside the barrier c."""


def gradient(xi: float, yi: float, peers_xy: NDArray[np.float64], p: PotentialConfig) -> Gradient:
    """∇_{r_i} V_i for robot i at (xi, yi) and peers at ``peers_xy`` (k, 2).

    The sum is correctly rounded (math.fsum), so it does not depend on the order in which
    peers are given: an agent process and the single-process simulator agree exactly.
    Plain float arithmetic: an agent has a handful of peers, where numpy's per-call cost
    dominates; +, -, *, / and sqrt round the same either way.
    """
    a1, a2 = _coefficients(p)
    floor = _COLLISION_MARGIN * (p.r_d - p.c)
    near: list[bool] = []
    fx: list[float] = []
    fy: list[float] = []
    collision = False
    for px, py in peers_xy.tolist():
        dx, dy = xi - px, yi - py
        d = math.sqrt(dx * dx + dy * dy)
        inside = d < p.R_s
        near.append(inside)
        if not inside:
            continue
        collision = collision or d <= p.c
        if d > 0:  # a coincident peer has no direction: it contributes nothing (but collides)
            w = _dJ(max(d - p.c, floor), a1, a2) / d
            fx.append(w * dx)
            fy.append(w * dy)
    return Gradient(math.fsum(fx), math.fsum(fy), np.array(near, dtype=bool), collision)


def total_potential(xy: NDArray[np.float64], p: PotentialConfig) -> float:
    """V of eq. (3): Σ_i V_i, each unordered pair counted twice, every pair saturated.

    Pairs beyond R_s count V_ij = J(R_s) (eq. (28)) rather than being left out of N_i: the
    two readings differ by a constant except where a pair crosses R_s, and only this one
    is continuous there, so V stays a Lyapunov function while the topology switches
    (leaving them out made V jump up by 2 J(R_s) each time two robots came into range).
    """
    i, j = _pairs(len(xy))
    diff = xy[i] - xy[j]
    return 2.0 * float(V(np.sqrt((diff**2).sum(axis=-1)), p).sum())


@functools.lru_cache(maxsize=64)
def _pairs(n: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """The unordered pairs of n robots, (i, j) with i < j (cached: the recorder asks every
    tick)."""
    return np.triu_indices(n, k=1)


def lyapunov_W1(
    xy: NDArray[np.float64],
    theta: NDArray[np.float64],
    theta_d: NDArray[np.float64],
    alpha: float,
    p: PotentialConfig,
) -> float:
    """W_1 of eq. (8): ½ Σ_i [V_i + α (θ_i - θ_id)²], angle errors wrapped."""
    e = np.angle(np.exp(1j * (theta - theta_d)))
    return 0.5 * (total_potential(xy, p) + alpha * float((e**2).sum()))
