"""The vectorized ``swarm sim``: every robot's control step of a tick at once.

The same mathematics as :func:`swarm.control.control_step` called per robot (the reference,
``swarm sim --exact``), operation for operation, over all robots:

* N_i of eq. (4) from a spatial neighbour search (:class:`swarm.neighbours.VerletList`: a
  sorted-cell search for R_s + skin, redone only when a robot has moved 0.45 skin), then the
  exact d_ij < R_s test on the same d_ij = sqrt(dx² + dy²) as :func:`swarm.gradient.gradient`
  (a pair exactly at R_s is out).
* ∇_{r_i} V_i of eq. (4) with J' of eqs. (28)-(29), each unordered pair evaluated once: the
  term of j on i is w (r_i - r_j), that of i on j exactly its negation. A pair at or inside
  the barrier (d ≤ c) is evaluated just above it and flagged; a coincident pair adds nothing.
* The per-robot sums are exactly ``math.fsum``'s, the per-robot path's (:func:`accurate_sums`),
  so the order in which the search lists the pairs cannot matter.
* Eqs. (5)-(7): u_f = -k_g ∇V_i·R_i, ω_f = -k_a wrap(θ_i - θ_id), θ_id = atan2(∂V/∂x, -∂V/∂y)
  (θ_i where ∇V_i = 0); followers add the tracking terms of eqs. (17)-(18), as eqs. (19)-(22).
* The inverse of eq. (2), then :func:`swarm.physics.step_robots` (saturation, eq. (2), the
  exact arc of eq. (1)) and :func:`swarm.kinematics.integrate` for the virtual leaders: the
  very calls of the per-robot path.

Every operation being the per-robot one, in the same order, the two paths agree to the bit
wherever numpy's and numba's sin, cos and atan2 are the C library's that ``math`` calls (as
on this project's machines; the tests allow 1e-9). Two loops run this: with numba installed,
:mod:`swarm.vsim_jit`'s compiled one (the same expressions, per robot, between rebuilds of the
neighbour list); without it, :func:`commands` in numpy, tick by tick.
"""

from __future__ import annotations

import math
from typing import NamedTuple, cast

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from . import vsim_jit
from .config import Config, PotentialConfig
from .gradient import COLLISION_MARGIN, coefficients
from .kinematics import integrate
from .neighbours import VerletList
from .physics import step_robots
from .trajectory import Trajectory
from .wheels import unicycle_to_wheels

__all__ = ["Commands", "accurate_sums", "backend", "commands", "formation_gradient",
           "simulate_vectorized", "wrap"]

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]
B = NDArray[np.bool_]

# Skin of the Verlet list, relative to R_s: candidates within 1.1 R_s (21 % more pairs than
# the neighbours themselves), rebuilt after a robot has moved 0.045 R_s (22.5 cm of the paper
# configs, 32 ticks at their top speed).
SKIN = 0.1


class Commands(NamedTuple):
    u: F64
    omega: F64
    theta_d: F64
    """θ_id of eq. (7) in its consistent form (θ_i itself where ∇V_i = 0)."""
    collision: B
    """Robot i has a neighbour at or inside the barrier c."""


def _bsum(index: I64, weights: F64, n: int) -> F64:
    """Σ weights over each index value (np.bincount: sequential, in the order given)."""
    return cast(F64, np.bincount(index, weights, minlength=n))


def _certain(r: F64, err: F64, bound: F64) -> B:
    """Is r the exact sum S rounded to nearest, knowing |S - r - err| ≤ bound?

    S lies within |err| + bound of r; r is S rounded if that is less than half the gap to
    r's neighbours (toward zero the gap halves at a power of two). An exact zero needs
    err = bound = 0."""
    m, e = np.frexp(r)
    half = np.ldexp(1.0, e - np.where(np.abs(m) == 0.5, 55, 54))
    return np.where(r == 0.0, (err == 0.0) & (bound == 0.0), np.abs(err) + bound < half)


def accurate_sums(index: I64, values: F64, n: int) -> F64:
    """Σ values[m] over index[m] == i, for i < n: exactly ``math.fsum`` of each group.

    One error-free split (Rump, Ogita and Oishi's ExtractVector): with σ_i = 2^e ≥ 4 Σ|v|,
    q = (σ_i + v) - σ_i is v rounded to a multiple of ulp(σ_i)/2 and lo = v - q is exact, so
    the q sum exactly in any order (their partial sums are such multiples below σ_i) and the
    lo, each below ulp(σ_i), with an error below k 2^-52 Σ|lo| (k terms). Their sum rounded
    once, r, is then the correctly rounded sum — what ``math.fsum`` returns — unless the
    exact sum may lie across a rounding boundary from it, within that error bound
    (:func:`_certain`; mostly exact ties of coarse terms, about 1 robot in 70 at N = 1000);
    those groups are summed again with ``math.fsum``. So the order of the pairs (the
    neighbour search's) cannot matter.
    """
    count = np.bincount(index, minlength=n)
    mag = _bsum(index, np.abs(values), n)
    _, e = np.frexp(4.0 * mag)
    sigma = np.ldexp(1.0, e)[index]
    q = (sigma + values) - sigma
    lo = values - q
    th = _bsum(index, q, n)
    tl = _bsum(index, lo, n)
    r = th + tl
    z = r - th
    err = (th - (r - z)) + (tl - z)  # TwoSum: th + tl = r + err exactly
    bound = count * _bsum(index, np.abs(lo), n) * 2.0**-51
    redo = np.flatnonzero(~(_certain(r, err, bound) | (mag == 0.0)))
    if len(redo):
        sel = np.flatnonzero(np.isin(index, redo))
        sel = sel[np.argsort(index[sel], kind="stable")]
        starts = np.searchsorted(index[sel], redo)
        for a, s in zip(redo.tolist(), starts.tolist(), strict=True):
            r[a] = math.fsum(values[sel[s:s + count[a]]].tolist())
    return r


class _Formation(NamedTuple):
    gx: F64
    gy: F64
    collision: B


def formation_gradient(xy: F64, i: I64, j: I64, p: PotentialConfig) -> _Formation:
    """∇_{r_i} V_i of eq. (4) for every robot, from candidate pairs (i, j) (each unordered
    pair once, a superset of the pairs within R_s), and which robots collide (d ≤ c)."""
    n = len(xy)
    a1, a2 = coefficients(p)
    floor = COLLISION_MARGIN * (p.r_d - p.c)
    dx = xy[i, 0] - xy[j, 0]
    dy = xy[i, 1] - xy[j, 1]
    d = np.sqrt(dx * dx + dy * dy)
    near = d < p.R_s
    s = np.maximum(d - p.c, floor)
    with np.errstate(divide="ignore", invalid="ignore"):
        w = (1.0 / s - a2 / (s * s) - a1) / d  # J'(d) / d, eqs. (28)-(29)
    w = np.where(near & (d > 0), w, 0.0)  # beyond R_s: J' = 0; coincident: no direction
    fx, fy = w * dx, w * dy
    both = np.concatenate((i, j))
    gx = accurate_sums(both, np.concatenate((fx, -fx)), n)
    gy = accurate_sums(both, np.concatenate((fy, -fy)), n)
    collision = np.zeros(n, dtype=bool)
    hit = near & (d <= p.c)
    collision[i[hit]] = True
    collision[j[hit]] = True
    return _Formation(gx, gy, collision)


def wrap(a: F64) -> F64:
    """Angles wrapped to (-π, π], equal to :func:`swarm.control.wrap` to the bit: fmod is
    exact, and so is the one subtraction of 2π that follows (Sterbenz)."""
    w = np.fmod(a, math.tau)
    w = np.where(w > math.pi, w - math.tau, w)
    return np.where(w < -math.pi, w + math.tau, np.where(w == -math.pi, math.pi, w))


def commands(
    q: F64, i: I64, j: I64, followers: I64, refs: F64, ref_u: F64, ref_omega: F64, cfg: Config
) -> Commands:
    """(u_i, ω_i) of eqs. (5)-(7) and (17)-(22) for all robots at poses ``q`` (n, 3).

    ``followers`` (m,) are the rows of q that track the virtual leaders at ``refs`` (m, 3)
    moving at (``ref_u``, ``ref_omega``); (i, j) are candidate pairs as for
    :func:`formation_gradient`. Every expression is the per-robot one of
    :func:`swarm.control.robot_command`, in the same order of operations.
    """
    x, y, th = q[:, 0], q[:, 1], q[:, 2]
    g = formation_gradient(q[:, :2], i, j, cfg.potential)
    s, c = np.sin(th), np.cos(th)
    u = -cfg.formation.k_g * (-g.gx * s + g.gy * c)
    flat = (g.gx == 0.0) & (g.gy == 0.0)
    theta_d = np.where(flat, th, np.arctan2(g.gx, -g.gy))
    omega = -cfg.formation.k_a * wrap(th - theta_d)
    if len(followers):
        tr = cfg.tracking
        f = followers
        sf, cf, thf = s[f], c[f], th[f]
        ex, ey = refs[:, 0] - x[f], refs[:, 1] - y[f]
        along = -ex * sf + ey * cf  # E_p^T R_i
        cross = ex * cf + ey * sf  # E_p^T R_ni
        rel = refs[:, 2] - thf
        u[f] = u[f] + (tr.k1 * along + ref_u * np.cos(rel))
        omega[f] = omega[f] + (-tr.k2 * ref_u * cross + tr.k3 * np.sin(rel) + ref_omega)
    return Commands(u, omega, theta_d, g.collision)


def backend() -> str:
    """Which loop :func:`simulate_vectorized` runs by default: "numba" or "numpy"."""
    return "numba" if vsim_jit.kernel() is not None else "numpy"


def _constants(cfg: Config) -> F64:
    """The scalars of :data:`swarm.vsim_jit.CONSTANTS`, in that order."""
    p, m = cfg.potential, cfg.robot
    a1, a2 = coefficients(p)
    values = {"R_s": p.R_s, "c": p.c, "floor": COLLISION_MARGIN * (p.r_d - p.c), "a1": a1,
              "a2": a2, "k_g": cfg.formation.k_g, "k_a": cfg.formation.k_a,
              "k1": cfg.tracking.k1, "k2": cfg.tracking.k2, "k3": cfg.tracking.k3,
              "wheel_radius": m.wheel_radius, "axle_length": m.axle_length,
              "max_wheel_speed": m.max_wheel_speed, "dt": cfg.run.dt}
    return np.array([values[name] for name in vsim_jit.CONSTANTS], dtype=np.float64)


def simulate_vectorized(
    cfg: Config, q0: F64, leaders0: F64, lu: F64, lw: F64, follower_rows: I64, *,
    progress: bool = False, jit: bool | None = None,
) -> Trajectory:
    """The closed loop of all robots, one vectorized control step per tick.

    ``q0`` (n, 3) start poses in id order; ``leaders0`` (m, 3), ``lu``, ``lw`` the virtual
    leaders in id order and ``follower_rows`` (m,) the row of each one's follower. With
    numba installed (and ``jit`` not False) the ticks between two rebuilds of the neighbour
    list run in :mod:`swarm.vsim_jit`'s compiled loop; otherwise (or with ``jit=False``) in
    numpy, tick by tick. ``jit=True`` insists on the compiled loop.
    """
    run = vsim_jit.kernel() if jit is not False else None
    if jit and run is None:
        raise RuntimeError("jit=True but numba is not installed")
    ids = cfg.robot_ids
    n, steps, dt = len(ids), cfg.steps, cfg.run.dt
    m = cfg.robot
    poses = np.empty((steps + 1, n, 3))
    poses[0] = q0
    leaders = np.empty((steps + 1, len(lu), 3))
    leaders[0] = leaders0
    u_applied = np.empty((steps, n))
    w_applied = np.empty((steps, n))
    near = VerletList(cfg.potential.R_s, SKIN * cfg.potential.R_s)
    with tqdm(total=steps, desc="sim", unit="tick", disable=not progress, leave=False) as bar:
        if run is not None:
            consts = _constants(cfg)
            leader_of = np.full(n, -1, dtype=np.int64)
            leader_of[follower_rows] = np.arange(len(follower_rows))
            k = 0
            while k < steps:
                i, j = near.rebuild(poses[k, :, :2])
                anchor = near.anchor
                assert anchor is not None
                robots = np.arange(n + 1)
                by_j = np.argsort(j, kind="stable")
                i_ptr = np.searchsorted(i, robots)
                j_ptr = np.searchsorted(j[by_j], robots)
                done = run(poses, leaders, u_applied, w_applied, k, steps, i, j, i_ptr,
                           j_ptr, by_j, anchor, near.limit2, leader_of, lu, lw, consts)
                bar.update(done - k)
                k = done
        else:
            for k in range(steps):
                q = poses[k]
                i, j, _ = near.update(q[:, :2])
                cmd = commands(q, i, j, follower_rows, leaders[k], lu, lw, cfg)
                wl, wr = unicycle_to_wheels(cmd.u, cmd.omega, m.wheel_radius, m.axle_length)
                poses[k + 1], u_applied[k], w_applied[k] = step_robots(q, wl, wr, cfg)
                leaders[k + 1] = integrate(leaders[k], lu, lw, dt)
                bar.update(1)
    return Trajectory.of_run(cfg, poses, u_applied, w_applied, leaders)
