"""The vectorized sim's tick loop compiled with numba: :mod:`swarm.vsim`'s mathematics in loops.

The same expressions as :func:`swarm.vsim.commands` (itself :func:`swarm.control.robot_command`
over arrays), the inverse of eq. (2), :func:`swarm.physics.step_robots` (saturation, eq. (2),
the exact arc of eq. (1), with ``np.sinc`` spelled out as numpy computes it) and
:func:`swarm.kinematics.integrate` for the leaders, in the same order of operations, run for
as many ticks as the Verlet list stays valid. Scalar ``math`` functions compile to the C
library's, the ones ``math`` and (here) numpy call; there is no fast-math, so no reassociation
or fused multiply-add. Each pair's term is computed once; each robot then sums its own terms
(as first and as second member of a pair, the latter negated, so no scattered writes) to
exactly ``math.fsum``'s result (Sum2 certified by its error bound, else :func:`_exact_sum`).

numba is optional: :func:`kernel` returns None without it and :mod:`swarm.vsim` runs its numpy
path. The compiled code is cached next to this file (``__pycache__``), so only the first run
on a machine pays the compilation (a few seconds).
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["CONSTANTS", "kernel"]

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

# Layout of the ``consts`` array the kernel takes.
CONSTANTS = ("R_s", "c", "floor", "a1", "a2", "k_g", "k_a", "k1", "k2", "k3", "wheel_radius",
             "axle_length", "max_wheel_speed", "dt")

_SINC_EPS = float(np.finfo(np.float64).eps)  # np.sinc's stand-in for a zero argument


def _term(vals: F64, a: int, t: int, i_ptr: I64, j_ptr: I64, by_j: I64) -> float:
    """Robot a's t-th term: vals[p] where a is a pair's first member, then -vals[p] where
    it is the second."""
    first = i_ptr[a + 1] - i_ptr[a]
    return vals[i_ptr[a] + t] if t < first else -vals[by_j[j_ptr[a] + t - first]]


def _fsum(vals: F64, a: int, k: int, i_ptr: I64, j_ptr: I64, by_j: I64,
          partials: F64) -> float:
    """``math.fsum`` of robot a's k terms: Shewchuk's partials and CPython's final
    half-even correction, step for step."""
    n = 0
    for t in range(k):
        x = _term(vals, a, t, i_ptr, j_ptr, by_j)
        i = 0
        for jj in range(n):
            y = partials[jj]
            if abs(x) < abs(y):
                x, y = y, x
            hi = x + y
            lo = y - (hi - x)
            if lo != 0.0:
                partials[i] = lo
                i += 1
            x = hi
        n = i
        if x != 0.0:
            partials[n] = x
            n += 1
    hi = 0.0
    lo = 0.0
    if n > 0:
        n -= 1
        hi = partials[n]
        while n > 0:
            x = hi
            n -= 1
            y = partials[n]
            hi = x + y
            lo = y - (hi - x)
            if lo != 0.0:
                break
        if n > 0 and ((lo < 0.0 and partials[n - 1] < 0.0) or
                      (lo > 0.0 and partials[n - 1] > 0.0)):
            y = lo * 2.0
            x = hi + y
            if y == x - hi:
                hi = x
    return hi


def _rounded(s: float, e: float, bound: float) -> tuple[float, bool]:
    """(r, certain): r = s + e rounded, and whether r is the exact sum S rounded, knowing
    |S - (s + e)| ≤ ``bound``.

    With bound 0, s + e is S and r its one rounding. Otherwise r is S rounded if S lies
    strictly within half the gap to r's neighbours (toward zero the gap halves at a power of
    two), as :func:`swarm.vsim._certain` decides it; the gap comes from Rump's branch-free
    ufp(r) = |(1 - 2^-53) φr - φr|, φ = 2^52 + 1 (the power of two at r's leading bit),
    valid for 2^-900 < |r| < 2^900 (outside, and for r = 0: "not certain")."""
    r = s + e
    if bound == 0.0:
        return r, True
    ar = abs(r)
    if not 2.0**-900 < ar < 2.0**900:
        return r, False
    z = r - s
    err = (s - (r - z)) + (e - z)
    phr = (2.0**52 + 1.0) * ar
    ufp = abs((1.0 - 2.0**-53) * phr - phr)
    half = ufp * (2.0**-54 if ar == ufp else 2.0**-53)
    return r, abs(err) + bound < half


def _exact_sum(vals: F64, a: int, k: int, i_ptr: I64, j_ptr: I64, by_j: I64,
               partials: F64) -> float:
    """The fallback of :func:`_sums`: a TwoSum cascade two deep (s, the exact errors of its
    additions summed in e, and the magnitudes of the exact errors of e's additions, so
    |S - (s + e)| ≤ lost); it decides where Sum2's bound could not, which is where the exact
    sum sits on a rounding tie (coarse terms, little cancellation: nothing is lost then).
    Else :func:`_fsum`."""
    s, e, lost = 0.0, 0.0, 0.0
    for t in range(k):
        v = _term(vals, a, t, i_ptr, j_ptr, by_j)
        r = s + v
        z = r - s
        u = (s - (r - z)) + (v - z)
        s = r
        r = e + u
        z = r - e
        lost += abs((e - (r - z)) + (u - z))
        e = r
    g, ok = _rounded(s, e, 2.0 * lost)
    return g if ok else _fsum(vals, a, k, i_ptr, j_ptr, by_j, partials)


def _sum2(fx: F64, fy: F64, a: int, i_ptr: I64, j_ptr: I64, by_j: I64,
          ) -> tuple[float, float, float, float, float, float]:
    """Sum2, the TwoSum cascade of Ogita, Rump and Oishi, over robot a's x- and y-terms:
    (s_x, e_x, Σ|v_x|, s_y, e_y, Σ|v_y|), where |S - (s + e)| ≤ γ²_{k-1} Σ|v| for k terms."""
    sx, ex, mx, sy, ey, my = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    for p in range(i_ptr[a], i_ptr[a + 1]):
        v = fx[p]
        r = sx + v
        z = r - sx
        ex += (sx - (r - z)) + (v - z)
        sx = r
        mx += abs(v)
        v = fy[p]
        r = sy + v
        z = r - sy
        ey += (sy - (r - z)) + (v - z)
        sy = r
        my += abs(v)
    for q in range(j_ptr[a], j_ptr[a + 1]):
        p = by_j[q]
        v = -fx[p]
        r = sx + v
        z = r - sx
        ex += (sx - (r - z)) + (v - z)
        sx = r
        mx += abs(v)
        v = -fy[p]
        r = sy + v
        z = r - sy
        ey += (sy - (r - z)) + (v - z)
        sy = r
        my += abs(v)
    return sx, ex, mx, sy, ey, my


def _run(poses: F64, leaders: F64, u_out: F64, w_out: F64, k: int, k_end: int,
         first: I64, second: I64, i_ptr: I64, j_ptr: I64, by_j: I64, anchor: F64, limit2: float,
         leader_of: I64, lu: F64, lw: F64, consts: F64) -> int:
    """Advance ``poses``/``leaders`` from tick k up to ``k_end``, filling ``u_out``/``w_out``
    (applied u, ω); stop early, returning the tick, when a robot has moved farther than
    √limit2 from ``anchor`` (the Verlet list is then stale).

    The list: unordered candidate pairs (first[p], second[p]) sorted by first, robot a's
    pairs as the first member at p in [i_ptr[a], i_ptr[a + 1]), as the second at by_j[t] for
    t in [j_ptr[a], j_ptr[a + 1]). ``leader_of[a]`` is the leader robot a follows, or -1.
    """
    R_s, c, floor, a1, a2 = consts[0], consts[1], consts[2], consts[3], consts[4]
    k_g, k_a, k1, k2, k3 = consts[5], consts[6], consts[7], consts[8], consts[9]
    r, L, wmax, dt = consts[10], consts[11], consts[12], consts[13]
    r_half, r_over_L = r / 2, -r / L
    pi, tau, sinc_eps = math.pi, 2.0 * math.pi, _SINC_EPS
    # sqrt(d2) rounded is < R_s only if d2 < R_s² exactly, so d2 < R_s² (1 + 2^-40) (above
    # the rounded square) keeps every pair the exact test would.
    reach2 = R_s * R_s * (1.0 + 2.0**-40)
    n, m, npairs = poses.shape[1], leaders.shape[1], len(first)
    fx_p, fy_p = np.empty(npairs), np.empty(npairs)
    partials = np.empty(64)  # fsum's partials: non-overlapping doubles, at most ~40
    while k < k_end:
        q = poses[k]
        for a in range(n):
            ex, ey = q[a, 0] - anchor[a, 0], q[a, 1] - anchor[a, 1]
            if ex * ex + ey * ey > limit2:
                return k
        # Terms of ∇V_i, eq. (4) with J' of eqs. (28)-(29): w (r_a - r_b), once per pair.
        for p in range(npairs):
            a, b = first[p], second[p]
            dx = q[a, 0] - q[b, 0]
            dy = q[a, 1] - q[b, 1]
            d2 = dx * dx + dy * dy
            fx = 0.0
            fy = 0.0
            if d2 < reach2:  # else d = sqrt(d2) ≥ R_s: J' = 0, and no square root is taken
                d = math.sqrt(d2)
                if d < R_s and d > 0:
                    s = max(d - c, floor)
                    w = (1.0 / s - a2 / (s * s) - a1) / d
                    fx = w * dx
                    fy = w * dy
            fx_p[p] = fx
            fy_p[p] = fy
        nxt = poses[k + 1]
        for a in range(n):
            # Σ_j of eq. (4), exactly math.fsum's result as in the per-robot path: Sum2,
            # certified by its error bound (4 γ²_{k-1} Σ|v| here) where it can be, else
            # decided by _exact_sum. (Written out here: as a function of its own, the loop
            # compiles about a third slower.)
            sx, ex, mx, sy, ey, my = _sum2(fx_p, fy_p, a, i_ptr, j_ptr, by_j)
            terms = i_ptr[a + 1] - i_ptr[a] + j_ptr[a + 1] - j_ptr[a]
            kk = float(terms) * float(terms) * 2.0**-104
            gx, ok = _rounded(sx, ex, kk * mx)
            if not ok:
                gx = _exact_sum(fx_p, a, terms, i_ptr, j_ptr, by_j, partials)
            gy, ok = _rounded(sy, ey, kk * my)
            if not ok:
                gy = _exact_sum(fy_p, a, terms, i_ptr, j_ptr, by_j, partials)
            # Eqs. (5)-(7).
            x, y, th = q[a, 0], q[a, 1], q[a, 2]
            s, co = math.sin(th), math.cos(th)
            u = -k_g * (-gx * s + gy * co)
            theta_d = th if gx == 0.0 and gy == 0.0 else math.atan2(gx, -gy)
            w = np.fmod(th - theta_d, tau)  # wrap(): math.remainder, into (-π, π]
            if w > pi:
                w -= tau
            elif w < -pi:
                w += tau
            if w == -pi:
                w = pi
            omega = -k_a * w
            f = leader_of[a]
            if f >= 0:  # eqs. (17)-(18), combined as (19)-(22)
                ex_ = leaders[k, f, 0] - x
                ey_ = leaders[k, f, 1] - y
                along = -ex_ * s + ey_ * co
                cross = ex_ * co + ey_ * s
                rel = leaders[k, f, 2] - th
                u = u + (k1 * along + lu[f] * math.cos(rel))
                omega = omega + (-k2 * lu[f] * cross + k3 * math.sin(rel) + lw[f])
            # Inverse of eq. (2), saturation, eq. (2), the exact arc of eq. (1).
            half_turn = L * omega / 2
            wl = (u - half_turn) / r
            wr = (-u - half_turn) / r
            wl = min(max(wl, -wmax), wmax)
            wr = min(max(wr, -wmax), wmax)
            uu = r_half * (wl - wr)
            ww = r_over_L * (wl + wr)
            u_out[k, a] = uu
            w_out[k, a] = ww
            half = ww * dt / 2  # integrate(): np.sinc(half / π) as numpy computes it
            yy = pi * (half / pi)
            if yy == 0.0:
                yy = sinc_eps
            chord = uu * dt * (math.sin(yy) / yy)
            theta_m = th + half
            nxt[a, 0] = x - chord * math.sin(theta_m)
            nxt[a, 1] = y + chord * math.cos(theta_m)
            nxt[a, 2] = th + ww * dt
        for f in range(m):  # the virtual leaders, integrate() likewise
            x, y, th = leaders[k, f, 0], leaders[k, f, 1], leaders[k, f, 2]
            half = lw[f] * dt / 2
            yy = pi * (half / pi)
            if yy == 0.0:
                yy = sinc_eps
            chord = lu[f] * dt * (math.sin(yy) / yy)
            theta_m = th + half
            leaders[k + 1, f, 0] = x - chord * math.sin(theta_m)
            leaders[k + 1, f, 1] = y + chord * math.cos(theta_m)
            leaders[k + 1, f, 2] = th + lw[f] * dt
        k += 1
    return k


_KERNEL: Callable[..., int] | None = None
_TRIED = False


def kernel() -> Callable[..., int] | None:
    """The compiled tick loop (``_run``'s signature), or None where numba is not installed."""
    global _KERNEL, _TRIED
    if not _TRIED:
        _TRIED = True
        try:
            numba: Any = importlib.import_module("numba")
        except ImportError:
            return None
        jit = numba.njit(cache=True, nogil=True)
        g = globals()
        # What _run calls, compiled first: numba resolves these globals when it compiles _run.
        for name in ("_term", "_fsum", "_rounded", "_exact_sum", "_sum2"):
            g[name] = jit(g[name])
        _KERNEL = jit(_run)
    return _KERNEL
