"""Robot i's potential gradient ∇_{r_i} V_i (the field of §3) in plain Python floats.

The one spelling of eq. (4)'s pair term with J' of eqs. (28)-(29): :func:`pair_force`, which
:func:`gradient` sums for an agent (and ``swarm sim --exact``) and the compiled fast sim
(:mod:`swarm.sim.kernel`) calls per neighbour pair, with the constants of
:class:`swarm.law.params.Field`. J'(d) is here too, shared with the array forms in
:mod:`swarm.analysis.potential`. No numpy here, so an agent
process, whose law this is, does not load it (``tests/agents``); only +, -, *, / and sqrt,
which round the same on every CPU. Distances are in the config's length unit (cm for the
paper configs); J' is in 1/length.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any, NamedTuple

from swarm.law.params import Field

__all__ = ["Gradient", "dJ", "gradient", "pair_force"]


def dJ(s: Any, a1: float, a2: float) -> Any:
    """J'(d) of eq. (29) at s = d - c, for a float or an array alike."""
    return 1.0 / s - a2 / (s * s) - a1


def pair_force(dx: float, dy: float, f: Field) -> tuple[float, float, bool, bool]:
    """Peer j's term of ∇_{r_i} V_i, eq. (4) differentiated: J'(d_ij) (r_i - r_j) / d_ij, for
    (dx, dy) = r_i - r_j; also whether j is in N_i (d_ij < R_s) and collides (d_ij <= c).

    Beyond R_s the term is exactly zero (J'(R_s) = 0, eq. (28) flat). A pair at or inside
    the barrier is evaluated just above it (a finite push apart); a coincident pair has no
    direction and adds nothing. The term of i on j is exactly the negation (same d, same w).
    """
    d = math.sqrt(dx * dx + dy * dy)
    if not d < f.R_s:
        return 0.0, 0.0, False, False
    if d == 0.0:
        return 0.0, 0.0, True, True
    w = dJ(max(d - f.c, f.floor), f.a1, f.a2) / d
    return w * dx, w * dy, True, d <= f.c


class Gradient(NamedTuple):
    gx: float
    gy: float
    """∇_{r_i} V_i, eq. (4) differentiated: Σ_j J'(d_ij) (r_i - r_j) / d_ij."""
    neighbours: list[bool]
    """Which of the given peers are in N_i (d_ij < R_s)."""
    collision: bool
    """Some peer is at or inside the barrier c."""


def gradient(xi: float, yi: float, peers_xy: Iterable[Sequence[float]],
             f: Field) -> Gradient:
    """∇_{r_i} V_i for robot i at (xi, yi) and peers at ``peers_xy``, (x, y) floats each
    (or (x, y, θ): the heading is not used).

    The sum is correctly rounded (math.fsum), so it does not depend on the order in which
    peers are given: an agent process, the exact sim and the compiled sim (which sums the
    same terms to the same correctly rounded value) agree exactly.
    """
    near: list[bool] = []
    fx: list[float] = []
    fy: list[float] = []
    collision = False
    for p in peers_xy:
        tx, ty, inside, hit = pair_force(xi - p[0], yi - p[1], f)
        near.append(inside)
        if inside:
            collision = collision or hit
            fx.append(tx)
            fy.append(ty)
    return Gradient(math.fsum(fx), math.fsum(fy), near, collision)
