"""The obstacle term of ∇V_i: a documented extension of eq. (4) to the config's obstacles.

Eq. (4) sums, over the peers j in N_i, J'(d_ij) (r_i - r_j)/d_ij. An obstacle o adds the same
saturated form with d the distance from r_i to its surface and r_i - r_j replaced by r_i - q_o,
q_o its core's nearest point (the unit vector is the surface's normal):

    ∇V_i += gain Σ_o J'_o(d_io) (r_i - q_o) / |r_i - q_o|,

J'_o being eq. (29)'s J' with its barrier c moved to ``clearance`` and its zero r_d to
``reach`` (R_s kept), used only below ``reach``: J'_o < 0 there (a push away), 0 at ``reach``
(an obstacle that comes within reach adds nothing at that moment, as a peer entering R_s),
and evaluated no nearer than just above its barrier (:data:`swarm.law.params.COLLISION_MARGIN`),
so never infinite. Only obstacles within ``reach`` <= R_s count: what an agent can see. With
no obstacle within reach ∇V_i is returned untouched (the paper's law, to the bit). The
constants, made once from ``[[obstacles]]`` and ``[avoidance]``:
:class:`swarm.law.params.Obstacles`.

The obstacles' terms are added in the config's order with plain ``+``, the same in an agent,
``swarm sim --exact`` and the compiled fast sim (:mod:`swarm.sim.kernel` compiles
:func:`with_obstacles`), so the three agree to the bit. Plain floats and ``math`` only; no
numpy (an agent process runs this).
"""

from __future__ import annotations

import math

from swarm.law.gradient import dJ
from swarm.law.params import Obstacles

__all__ = ["obstacle_force", "surface", "with_obstacles"]


def surface(x: float, y: float, j: int, o: Obstacles) -> tuple[float, float, float, float]:
    """Obstacle j seen from (x, y): the distance to its surface (< 0 inside), and (ex, ey)
    from the nearest point of its core segment to (x, y), of length ``dist`` (its surface's
    normal there, unnormalised): (d, ex, ey, dist). What a constraint on obstacles needs too
    (a safety filter's)."""
    ax, ay = o.ax[j], o.ay[j]
    dx, dy = o.bx[j] - ax, o.by[j] - ay
    den = dx * dx + dy * dy
    s = 0.0 if den == 0.0 else min(max(((x - ax) * dx + (y - ay) * dy) / den, 0.0), 1.0)
    ex, ey = x - (ax + s * dx), y - (ay + s * dy)
    dist = math.sqrt(ex * ex + ey * ey)
    return dist - o.radius[j], ex, ey, dist


def obstacle_force(x: float, y: float, j: int, o: Obstacles) -> tuple[float, float, bool]:
    """Obstacle j's term of ∇V_i for robot i at (x, y), and whether it is within reach."""
    d, ex, ey, dist = surface(x, y, j, o)
    if not d < o.reach:
        return 0.0, 0.0, False
    if dist == 0.0:
        return 0.0, 0.0, True  # on the core itself: no direction
    w = o.gain * dJ(max(d - o.clearance, o.floor), o.a1, o.a2) / dist
    return w * ex, w * ey, True


def with_obstacles(x: float, y: float, gx: float, gy: float, o: Obstacles
                   ) -> tuple[float, float]:
    """∇V_i = (gx, gy) of the peers plus the terms of the obstacles within reach, in order."""
    ox, oy, near = 0.0, 0.0, False
    for j in range(len(o.radius)):
        fx, fy, inside = obstacle_force(x, y, j, o)
        if inside:
            ox, oy, near = ox + fx, oy + fy, True
    if not near:
        return gx, gy
    return gx + ox, gy + oy
