"""Robot i's potential gradient ∇_{r_i} V_i (the field of §3) in plain Python floats.

The coefficients of eq. (29) and J'(d) are here too, shared with the array forms in
:mod:`swarm.potential` and :mod:`swarm.vsim`. This module needs no numpy, so an agent
process, whose law this is, does not load it (a smaller process; ``tests/agents``).
Distances are in the config's length unit (cm for the paper configs); J' is in 1/length.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any, NamedTuple

from .config import PotentialConfig

__all__ = ["COLLISION_MARGIN", "Gradient", "coefficients", "dJ", "gradient"]

COLLISION_MARGIN = 1e-3
"""How far above the barrier a distance d <= c is evaluated, relative to r_d - c: a huge but
finite repulsion, never NaN or infinity (the wheel-speed limit bounds what it does)."""


def coefficients(p: PotentialConfig) -> tuple[float, float]:
    """a_1 and a_2 of eq. (29)."""
    den = p.r_d - 2 * p.c + p.R_s
    return 1.0 / den, (p.R_s - p.c) * (p.r_d - p.c) / den


def dJ(s: Any, a1: float, a2: float) -> Any:
    """J'(d) of eq. (29) at s = d - c, for a float or an array alike."""
    return 1.0 / s - a2 / (s * s) - a1


class Gradient(NamedTuple):
    gx: float
    gy: float
    """∇_{r_i} V_i, eq. (4) differentiated: Σ_j J'(d_ij) (r_i - r_j) / d_ij."""
    neighbours: list[bool]
    """Which of the given peers are in N_i (d_ij < R_s)."""
    collision: bool
    """Some peer is at or inside the barrier c."""


def gradient(xi: float, yi: float, peers_xy: Iterable[tuple[float, float]],
             p: PotentialConfig) -> Gradient:
    """∇_{r_i} V_i for robot i at (xi, yi) and peers at ``peers_xy``, (x, y) floats each.

    The sum is correctly rounded (math.fsum), so it does not depend on the order in which
    peers are given: an agent process and the single-process simulator agree exactly.
    Plain float arithmetic: an agent has a handful of peers, where numpy's per-call cost
    dominates; +, -, *, / and sqrt round the same either way.
    """
    a1, a2 = coefficients(p)
    floor = COLLISION_MARGIN * (p.r_d - p.c)
    near: list[bool] = []
    fx: list[float] = []
    fy: list[float] = []
    collision = False
    for px, py in peers_xy:
        dx, dy = xi - px, yi - py
        d = math.sqrt(dx * dx + dy * dy)
        inside = d < p.R_s
        near.append(inside)
        if not inside:
            continue
        collision = collision or d <= p.c
        if d > 0:  # a coincident peer has no direction: it contributes nothing (but collides)
            w = dJ(max(d - p.c, floor), a1, a2) / d
            fx.append(w * dx)
            fy.append(w * dy)
    return Gradient(math.fsum(fx), math.fsum(fy), near, collision)
