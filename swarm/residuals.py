"""Theorem 1's residuals, measured: what a run's errors settle to.

The theorem (§5, proof by eqs. (23)-(27)) claims that ‖∇V‖ (the formation), e_1 and e_3 of
eq. (24) (each follower against its virtual leader) and so |E_p| of eq. (16) tend to a
residual set of order O(α), made smaller by larger k_a, k_g, k_3 and k_1. Its constants are
not explicit: α is any weight of the Lyapunov function (23) small enough for the matrix C_1
of (27) and the cross terms to be dominated, which the proof asserts via Schur's complement
without a value, and L_a, L_1i, L_2ij of (26)-(27) are not defined in terms of the config.
So no bound is printed beside the measurement; what is checked instead are the trends the
theorem predicts (``tests/swarm/test_theorem.py`` and the shipped sweep
``configs/sweeps/theorem1.toml``): the residual of each error falls as its gain rises, and
grows with the leaders' velocities, the bounded terms (u_rlv, ω_rlv ≤ l_r) of (26)-(27)
that the O(α) residual answers. A figure is the largest over the run's last quarter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .gradient import gradient
from .trajectory import Trajectory

__all__ = ["GRADIENT_UP_TO", "Residuals", "residuals"]

GRADIENT_UP_TO = 100
"""Robots up to which ‖∇V‖ is measured (each robot against every other, every tick of the
last quarter: quadratic in the robots)."""


@dataclass(frozen=True)
class Residuals:
    gradient: float | None
    """max ‖∇_{r_i} V_i‖ over every robot (None beyond :data:`GRADIENT_UP_TO` robots)."""
    e1: float | None
    """max |e_1i| over the followers: the along-heading error of eq. (24) (None: no leader)."""
    e3: float | None
    """max |e_3i|, the heading error θ_rlv - θ_i wrapped to (-π, π] (rad)."""


def residuals(traj: Trajectory) -> Residuals:
    """The largest of each error over the last quarter of the run."""
    tail = slice(len(traj.t) - max(1, len(traj.t) // 4), None)
    poses, leaders = traj.poses[tail], traj.leaders[tail]
    pot = traj.config.potential
    grad: float | None = None
    if poses.shape[1] <= GRADIENT_UP_TO:
        grad = 0.0
        for xy in poses[:, :, :2].tolist():
            for i, (x, y) in enumerate(xy):
                g = gradient(x, y, xy[:i] + xy[i + 1:], pot)
                grad = max(grad, math.hypot(g.gx, g.gy))
    ids = traj.robot_ids.tolist()
    e1: float | None = None
    e3: float | None = None
    for m, follower in enumerate(traj.followers.tolist()):
        q, ref = poses[:, ids.index(follower)], leaders[:, m]
        ex, ey, th = ref[:, 0] - q[:, 0], ref[:, 1] - q[:, 1], q[:, 2]
        along = float(np.abs(-np.sin(th) * ex + np.cos(th) * ey).max())
        heading = float(np.abs(np.angle(np.exp(1j * (ref[:, 2] - th)))).max())
        e1, e3 = max(e1 or 0.0, along), max(e3 or 0.0, heading)
    return Residuals(grad, e1, e3)
