"""The saturated potential of §6, eqs. (28)-(29), over arrays of distances, and the
swarm's Lyapunov functions, eqs. (3) and (8). One robot's gradient is :mod:`swarm.law.gradient`.

Distances are in the config's length unit (cm for the paper configs); J' is in 1/length.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from swarm.config.model import PotentialConfig
from swarm.law.gradient import dJ
from swarm.law.params import COLLISION_MARGIN, coefficients

__all__ = ["J", "J_prime", "V", "lyapunov_W1", "potential_of_distances",
           "total_potential"]


def _J_at(s: Any, a1: float, a2: float, log: Callable[[Any], Any]) -> Any:
    """J(d) of eq. (29) at s = d - c > 0, for a float (``math.log``) or an array (``np.log``)."""
    return log(s) + a2 / s - a1 * s


def J(d: ArrayLike, p: PotentialConfig) -> NDArray[np.float64]:
    """Eq. (29), for c < d; +inf at or below the barrier c."""
    a1, a2 = coefficients(p)
    s = np.asarray(d, dtype=float) - p.c
    above = s > 0
    s = np.where(above, s, 1.0)  # at or below the barrier: no log of s <= 0 (no warning)
    return np.where(above, _J_at(s, a1, a2, np.log), np.inf)


def V(d: ArrayLike, p: PotentialConfig) -> NDArray[np.float64]:
    """Eq. (28): J(d) below R_s, the constant J(R_s) from R_s on (J of min(d, R_s))."""
    return J(np.minimum(np.asarray(d, dtype=float), p.R_s), p)


def potential_of_distances(ds: Iterable[float], p: PotentialConfig) -> float:
    """V of eq. (3) from the distance of every unordered pair, in Python floats: twice the
    correctly rounded sum of V_ij = J(min(d, R_s)) (eq. (28)), +inf if a pair is at or
    inside c. :func:`total_potential` without arrays, for the recorder's potential channel
    (its tick loop has the distances already; a few pairs, where numpy's per-call cost
    dominates). Equal to it but for the last bits (``math.log`` and ``fsum``)."""
    a1, a2 = coefficients(p)
    terms = []
    for d in ds:
        s = min(d, p.R_s) - p.c
        if s <= 0:
            return math.inf
        terms.append(_J_at(s, a1, a2, math.log))
    return 2.0 * math.fsum(terms)


def J_prime(d: ArrayLike, p: PotentialConfig) -> NDArray[np.float64]:
    """dV/dd from eqs. (28)-(29): 1/(d-c) - a2/(d-c)^2 - a1 below R_s, 0 from R_s on.

    Zero at d = r_d (the minimum) and at d = R_s (so the saturation is C^1 and a peer
    entering range adds no force). At or below c it is evaluated just above the barrier.
    """
    a1, a2 = coefficients(p)
    d = np.asarray(d, dtype=float)
    s = np.maximum(d - p.c, COLLISION_MARGIN * (p.r_d - p.c))
    return np.where(d < p.R_s, dJ(s, a1, a2), 0.0)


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
