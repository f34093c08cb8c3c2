"""Theorem 1's residuals, measured: what a run's errors settle to.

The theorem (§5, proof by eqs. (23)-(27)) claims that ‖∇V‖ (the formation), e_1 and e_3 of
eq. (24) (each follower against its virtual leader) and so |E_p| of eq. (16) tend to a
residual set of order O(α), made smaller by larger k_a, k_g, k_3 and k_1. Its constants are
not explicit: α is any weight of the Lyapunov function (23) small enough for the matrix C_1
of (27) and the cross terms to be dominated, which the proof asserts via Schur's complement
without a value, and L_a, L_1i, L_2ij of (26)-(27) are not defined in terms of the config.
So no bound is printed beside the measurement; what is checked instead are the trends the
theorem predicts (``tests/swarm/analysis/test_theorem.py`` and the shipped sweep
``configs/sweeps/theorem1.csv``): the residual of each error falls as its gain rises, and
grows with the leaders' velocities, the bounded terms (u_rlv, ω_rlv ≤ l_r) of (26)-(27)
that the O(α) residual answers. A figure is the largest over the run's last quarter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from swarm.analysis.per_row import per_row
from swarm.analysis.potential import J_prime
from swarm.config.model import PotentialConfig
from swarm.law.control import wrap
from swarm.sim.neighbours import verlet_spans
from swarm.sim.trajectory import Trajectory

__all__ = ["GRADIENT_UP_TO", "Residuals", "largest_gradients", "residuals"]

GRADIENT_UP_TO = 200
"""Robots up to which ‖∇V‖ is measured: its cost grows with the robots' pairs within R_s,
0.13 s for a 50-robot swarm's minute, 0.2 s for 100 robots', but 1.1 s for 1000 robots' 20 s
(half the fast sim's own time), so larger swarms go without it."""

_TERMS = 50_000
"""Pair terms (ticks x pairs) computed at once: temporary arrays that stay in the cache
(20 times faster than a block of 2,000,000 for a 50-robot swarm, measured)."""
_SKIN = 0.25
"""The Verlet list's skin, relative to R_s: candidates within 1.25 R_s (the list's rebuilds
are cheap beside the terms of candidates beyond R_s that a wider skin keeps)."""
_SPAN_LOOK = 2_000_000
"""Robot positions read at once when looking for where a Verlet list goes stale."""


@dataclass(frozen=True)
class Residuals:
    gradient: float | None
    """max ‖∇_{r_i} V_i‖ over every robot (None beyond :data:`GRADIENT_UP_TO` robots)."""
    e1: float | None
    """max |e_1i| over the followers: the along-heading error of eq. (24) (None: no leader)."""
    e3: float | None
    """max |e_3i|, the heading error θ_rlv - θ_i wrapped to (-π, π] (rad)."""


def largest_gradients(poses: NDArray[np.float64], p: PotentialConfig) -> NDArray[np.float64]:
    """At each tick of ``poses`` (ticks, n, >= 2), the largest over the robots of
    ‖∇_{r_i} V_i‖ = ‖Σ_{j ∈ N_i} J'(d_ij) (r_i - r_j) / d_ij‖ (eq. (4) differentiated, J' of
    eqs. (28)-(29) as :func:`swarm.analysis.potential.J_prime`).

    Each tick's pairs within R_s come from :func:`swarm.sim.neighbours.verlet_spans`, their terms
    for a block of ticks at once; each robot's terms are summed in pair order (``bincount``:
    the same float on every CPU, within rounding of the agents' correctly rounded sum)."""
    ticks, n = poses.shape[:2]
    out = np.zeros(ticks)
    for k, end, i, j in verlet_spans(poses, p.R_s, _SKIN * p.R_s, _SPAN_LOOK):
        if not len(i):
            continue
        block = max(1, _TERMS // len(i))
        for lo in range(k, end, block):
            q = poses[lo : min(end, lo + block)]
            dx, dy = (q[:, i, 0] - q[:, j, 0]).ravel(), (q[:, i, 1] - q[:, j, 1]).ravel()
            d = np.sqrt(dx * dx + dy * dy)
            near = np.flatnonzero((d < p.R_s) & (d > 0))  # the rest add exactly nothing
            tick, pair = np.divmod(near, len(i))  # the flat terms are (tick, pair) row-major
            at_i, at_j, size = tick * n + i[pair], tick * n + j[pair], len(q) * n
            w = J_prime(d[near], p) / d[near]
            gx, gy = (np.bincount(at_i, t, size) - np.bincount(at_j, t, size)
                      for t in (w * dx[near], w * dy[near]))
            out[lo : lo + len(q)] = np.sqrt(gx * gx + gy * gy).reshape(len(q), n).max(axis=1)
    return out


def residuals(traj: Trajectory) -> Residuals:
    """The largest of each error over the last quarter of the run."""
    tail = slice(len(traj.t) - max(1, len(traj.t) // 4), None)
    poses, leaders = traj.poses[tail], traj.leaders[tail]
    grad = (float(largest_gradients(poses, traj.config.potential).max())
            if poses.shape[1] <= GRADIENT_UP_TO else None)
    ids = traj.robot_ids.tolist()
    e1: float | None = None
    e3: float | None = None
    for m, follower in enumerate(traj.followers.tolist()):
        q, ref = poses[:, ids.index(follower)], leaders[:, m]
        along = per_row(lambda x, y, th, rx, ry: abs(-(rx - x) * math.sin(th)
                                                     + (ry - y) * math.cos(th)),
                        q[:, 0], q[:, 1], q[:, 2], ref[:, 0], ref[:, 1])
        heading = per_row(lambda th, rth: abs(wrap(rth - th)), q[:, 2], ref[:, 2])
        e1, e3 = max(e1 or 0.0, float(along.max())), max(e3 or 0.0, float(heading.max()))
    return Residuals(grad, e1, e3)
