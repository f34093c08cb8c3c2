"""The safety filter: decentralised barrier certificates between a controller and the wheels.

Robot i changes the (u, ω) its law asks for as little as it can so that it keeps its half of
a barrier constraint with every neighbour it senses (Wang, Ames & Egerstedt 2017, "Safety
barrier certificates for collisions-free multirobot systems", the decentralised form), and
stays within its wheel limits. In plain floats and ``math`` (no numpy: the agent process runs
it), solved exactly, so the agent, ``swarm sim --exact``, the compiled fast sim
(:mod:`swarm.sim.kernel` compiles these functions as they are) and ``swarm replay --verify``
agree to the bit.

**The projected point.** A unicycle cannot move sideways, so the constraints are written on
the point p = (x, y) + d R(θ) a distance d ahead of the wheel axle, with eq. (1)'s heading
R(θ) = [-sin θ, cos θ] (θ = 0 along +y; Robotarium's ``rps`` has θ = 0 along +x). Its
velocity is v = u R(θ) + d ω R'(θ), R'(θ) = [-cos θ, -sin θ]: R and R' are orthonormal, so in
z = (u, d ω) the map is a rotation, v·w = z·(R·w, R'·w) and ‖v - v̂‖ = ‖z - ẑ‖.

**The pair constraint.** With Δ = p_i - p_j and h_ij = ‖Δ‖² - (r + 2d)² (r = ``radius``: the
projected points kept r + 2d apart keep the centres, each within d of its point, r apart),
the barrier condition dh/dt ≥ -γ h is 2Δ·(v_i - v_j) ≥ -γ h. Robot i keeps its half,

    -2 Δ·v_i ≤ γ/2 h_ij,   i.e.   a·z ≤ b,  a = (-2 Δ·R(θ_i), -2 Δ·R'(θ_i)),  b = γ/2 h_ij,

and j its own (Δ → -Δ); together they are the pair's condition. A neighbour whose centres are
beyond the reach of :func:`swarm.config.safety.reach` cannot make its row bind within the
wheel limits, and is left out (:func:`barrier_row`).

**The obstacle constraint.** An obstacle o (:mod:`swarm.law.obstacles`: the points within
ρ_o of a core segment, a disc's of one point) does not move, so robot i takes the WHOLE
condition, not half. With q_o the core's point nearest p_i, e = p_i - q_o (both from
:func:`swarm.law.obstacles.surface` at p_i) and

    h_io = ‖e‖² - (ρ_o + r + d)²,

keeping h_io ≥ 0 keeps p_i at least ρ_o + r + d from the core, so the centre, within d of
p_i, at least ρ_o + r from it: r from the obstacle's surface (r = ``radius`` as for a pair;
the pair's h_ij is this with a core of one point moving, ρ = 0 and the neighbour's own d). The
squared distance to a convex set is differentiable with gradient 2e, so dh_io/dt = 2e·v_i and
dh/dt ≥ -γ h is

    -2 e·v_i ≤ γ h_io,   i.e.   a·z ≤ b,  a = (-2 e·R(θ_i), -2 e·R'(θ_i)),  b = γ h_io,

the pair row's a with e for Δ and twice its b. The row can bind only if some z within the
wheel limits breaks it: |a·z| ≤ 2‖e‖ z_max (a·z = -2 v·e, ‖v‖ = ‖z‖ ≤ z_max, the top speed
of :func:`swarm.config.safety.top_speed`), so an obstacle with γ h_io ≥ 2‖e‖ z_max is left
out (:func:`obstacle_row`); with the defaults on the paper robot that is beyond about 47 cm
from its surface. Obstacles come after the neighbours, in the config's order; with none, or without
``[safety]``, nothing changes. On the core itself (e = 0, h < 0) the row is 0·z ≤ b < 0: no
candidate is feasible, and the robot stops.

**The wheel limits.** |ω_e|, |ω_d| ≤ ω_max through the inverse of eq. (2),
ω_e = (u - Lω/2)/r_w, ω_d = (-u - Lω/2)/r_w: four rows ±z_1 ± κ z_2 ≤ v_max, κ = L/(2d),
v_max = r_w ω_max (:func:`wheel_rows`).

**The QP.** ẑ is the command the robot would carry out: the law's (u, ω) with its wheels
saturated as the world saturates them (:func:`swarm.law.wheels.saturate`, eq. (2)). If ẑ
keeps every barrier row, the law's command passes untouched (``PASSED``). Else

    min ‖z - ẑ‖²  subject to  a_k·z ≤ b_k  (the barrier rows, then the four wheel rows),

a projection onto a convex polygon, whose solution has at most two active rows. Solved
exactly by enumerating the active sets (:func:`solve`): none (ẑ itself), each row k alone
(ẑ - (a_k·ẑ - b_k)/‖a_k‖² a_k, when a_k·ẑ > b_k), each pair (k, l) of non-parallel rows (the
lines' intersection, Cramer's rule); the feasible candidate of least cost is the optimum
(every candidate that is feasible costs at least the optimum's, and the optimum is one of
them); ties keep the first in that order (rows in neighbour id order, then the obstacles'),
so the result is one deterministic function of the inputs. Feasibility allows
:data:`TOLERANCE` relative to the row's magnitudes (a candidate on a line is on it only to
rounding). No feasible candidate: the
polygon is empty (possible only once some h_ij or h_io < 0), and the robot stops (u = ω = 0,
``STOPPED``). Otherwise ``INTERVENED`` with u = z_1, ω = z_2 / d. Lengths in the config's
unit, γ in 1/s.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, MutableSequence, Sequence

from swarm.law.obstacles import surface
from swarm.law.params import NO_OBSTACLES, Body, Obstacles, Safety
from swarm.law.wheels import saturate, unicycle_to_wheels, wheels_to_unicycle

__all__ = ["INTERVENED", "PASSED", "STOPPED", "TOLERANCE", "barrier_row", "feasible",
           "filter_rows", "obstacle_row", "safety_filter", "solve", "wheel_rows"]

PASSED = 0
"""The law's command kept every constraint and went to the wheels untouched."""
INTERVENED = 1
"""The filter changed the command."""
STOPPED = 2
"""No command met every constraint: the robot was stopped."""

TOLERANCE = 1e-9
"""How far past a row a candidate may be and still count as on its feasible side, relative to
|b| + |a_1 z_1| + |a_2 z_2| (the rounding of a point computed on the row is ~1e-16 of it)."""

_WHEEL_ROWS = 4


def barrier_row(x: float, y: float, s: float, c: float, xj: float, yj: float, thj: float,
                sf: Safety) -> tuple[float, float, float, bool]:
    """Neighbour j's half constraint a·z ≤ b on robot i at (x, y) with heading sin θ_i = s,
    cos θ_i = c: (a_1, a_2, b, True); or (0, 0, 0, False) when j is beyond the reach."""
    dx, dy = x - xj, y - yj
    if not dx * dx + dy * dy < sf.reach2:
        return 0.0, 0.0, 0.0, False
    d = sf.d
    ex = dx - d * s + d * math.sin(thj)  # Δ = p_i - p_j, p = (x, y) + d R(θ)
    ey = dy + d * c - d * math.cos(thj)
    return (2.0 * (ex * s - ey * c), 2.0 * (ex * c + ey * s),
            sf.half_gain * (ex * ex + ey * ey - sf.R2), True)


def obstacle_row(x: float, y: float, s: float, c: float, j: int, o: Obstacles, sf: Safety
                 ) -> tuple[float, float, float, bool]:
    """Obstacle j's whole constraint a·z ≤ b on robot i at (x, y) with heading sin θ_i = s,
    cos θ_i = c: (a_1, a_2, b, True); or (0, 0, 0, False) when it cannot bind within the
    wheel limits (the module's docstring)."""
    d = sf.d
    _, ex, ey, dist = surface(x - d * s, y + d * c, j, o)  # e = p - q_o, p = (x, y) + d R(θ)
    far = o.radius[j] + sf.margin
    b = 2.0 * sf.half_gain * (ex * ex + ey * ey - far * far)
    if not b < 2.0 * dist * sf.z_max:
        return 0.0, 0.0, 0.0, False
    return 2.0 * (ex * s - ey * c), 2.0 * (ex * c + ey * s), b, True


def wheel_rows(a1: MutableSequence[float], a2: MutableSequence[float],
               b: MutableSequence[float], m: int, sf: Safety) -> int:
    """The four wheel-limit rows ±z_1 ± κ z_2 ≤ v_max written at m..m+3; returns m + 4."""
    k, v = sf.kappa, sf.v_max
    a1[m], a2[m], b[m] = 1.0, -k, v  # ω_e ≤ ω_max
    a1[m + 1], a2[m + 1], b[m + 1] = -1.0, k, v  # -ω_e ≤ ω_max
    a1[m + 2], a2[m + 2], b[m + 2] = -1.0, -k, v  # ω_d ≤ ω_max
    a1[m + 3], a2[m + 3], b[m + 3] = 1.0, k, v  # -ω_d ≤ ω_max
    return m + _WHEEL_ROWS


def feasible(z1: float, z2: float, a1: Sequence[float], a2: Sequence[float],
             b: Sequence[float], m: int) -> bool:
    """Whether z keeps the first m rows (to :data:`TOLERANCE`)."""
    for k in range(m):
        p, q = a1[k] * z1, a2[k] * z2
        if p + q - b[k] > TOLERANCE * (abs(b[k]) + abs(p) + abs(q)):
            return False
    return True


def _cost(e1: float, e2: float) -> float:
    """‖z - ẑ‖² for z - ẑ = (e1, e2) (products: ``**`` would be numpy's power in numba)."""
    return e1 * e1 + e2 * e2


def solve(t1: float, t2: float, a1: Sequence[float], a2: Sequence[float], b: Sequence[float],
          m: int) -> tuple[float, float, bool]:
    """argmin ‖z - t‖² over the first m rows a_k·z ≤ b_k, by the active-set enumeration of
    the module's docstring: (z_1, z_2, True), or (0, 0, False) when no candidate is feasible."""
    if feasible(t1, t2, a1, a2, b, m):
        return t1, t2, True
    best, z1, z2 = math.inf, 0.0, 0.0
    for k in range(m):
        nn = a1[k] * a1[k] + a2[k] * a2[k]
        over = a1[k] * t1 + a2[k] * t2 - b[k]
        if nn == 0.0 or not over > 0.0:
            continue
        lam = over / nn
        c1, c2 = t1 - lam * a1[k], t2 - lam * a2[k]
        cost = _cost(c1 - t1, c2 - t2)
        if cost < best and feasible(c1, c2, a1, a2, b, m):
            best, z1, z2 = cost, c1, c2
    for k in range(m):
        for n in range(k + 1, m):
            det = a1[k] * a2[n] - a2[k] * a1[n]
            if det == 0.0:
                continue
            c1 = (b[k] * a2[n] - a2[k] * b[n]) / det
            c2 = (a1[k] * b[n] - b[k] * a1[n]) / det
            cost = _cost(c1 - t1, c2 - t2)
            if cost < best and feasible(c1, c2, a1, a2, b, m):
                best, z1, z2 = cost, c1, c2
    return z1, z2, best < math.inf


def filter_rows(u: float, omega: float, a1: MutableSequence[float],
                a2: MutableSequence[float], b: MutableSequence[float], m: int, sf: Safety,
                body: Body) -> tuple[float, float, int]:
    """The filtered (u, ω) and the verdict (``PASSED``, ``INTERVENED``, ``STOPPED``) for the
    law's (u, ω), given the m barrier rows at the front of a1, a2, b (room for four more)."""
    if m == 0:
        return u, omega, PASSED
    wl, wr = unicycle_to_wheels(u, omega, body.r, body.L)
    us, ws = wheels_to_unicycle(saturate(wl, body.max_wheel_speed),
                                saturate(wr, body.max_wheel_speed), body.r, body.L)
    t1, t2 = us, sf.d * ws
    if feasible(t1, t2, a1, a2, b, m):
        return u, omega, PASSED
    z1, z2, ok = solve(t1, t2, a1, a2, b, wheel_rows(a1, a2, b, m, sf))
    if not ok:
        return 0.0, 0.0, STOPPED
    return z1, z2 / sf.d, INTERVENED


def safety_filter(u: float, omega: float, pose: tuple[float, float, float],
                  peers: Iterable[Sequence[float]], sf: Safety, body: Body,
                  obstacles: Obstacles = NO_OBSTACLES) -> tuple[float, float, int]:
    """Robot i's (u, ω) through the filter, from its pose, its neighbours' (x, y, θ) in id
    order and the obstacles: :func:`barrier_row` for each neighbour, :func:`obstacle_row`
    for each obstacle in order, then :func:`filter_rows`."""
    x, y, th = pose
    s, c = math.sin(th), math.cos(th)
    a1: list[float] = []
    a2: list[float] = []
    b: list[float] = []
    for xj, yj, thj in peers:
        p, q, r, binds = barrier_row(x, y, s, c, xj, yj, thj, sf)
        if binds:
            a1.append(p)
            a2.append(q)
            b.append(r)
    for j in range(len(obstacles.radius)):
        p, q, r, binds = obstacle_row(x, y, s, c, j, obstacles, sf)
        if binds:
            a1.append(p)
            a2.append(q)
            b.append(r)
    m = len(a1)
    room = [0.0] * _WHEEL_ROWS
    a1 += room
    a2 += room
    b += room
    return filter_rows(u, omega, a1, a2, b, m, sf, body)
