"""Each robot's Σ_j of eq. (4) in the compiled fast sim, exactly ``math.fsum``'s result.

The per-robot path sums the pair terms of :func:`swarm.law.gradient.pair_force` with
``math.fsum`` (correctly rounded, so the order of the peers cannot matter); the compiled loop
(:mod:`swarm.sim.kernel`) must reach the same float without Python's fsum. It runs Sum2 (Ogita,
Rump and Oishi) and keeps its result where Sum2's error bound proves it correctly rounded;
else a deeper TwoSum cascade decides, else Shewchuk's partials as CPython's fsum computes them.
Plain Python over float64 arrays, compiled by numba; no transcendental function.

A robot's terms are read in place from the pair list: robot a's t-th term is the pair value
where a is the pair's first member, then the negated value where it is the second.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["exact_sum", "force_sums", "fsum_terms", "rounded", "term"]

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]


def term(vals: F64, a: int, t: int, i_ptr: I64, j_ptr: I64, by_j: I64) -> float:
    """Robot a's t-th term: vals[p] where a is a pair's first member, then -vals[p] where
    it is the second."""
    first = i_ptr[a + 1] - i_ptr[a]
    return vals[i_ptr[a] + t] if t < first else -vals[by_j[j_ptr[a] + t - first]]


def fsum_terms(vals: F64, a: int, k: int, i_ptr: I64, j_ptr: I64, by_j: I64,
               partials: F64) -> float:
    """``math.fsum`` of robot a's k terms: Shewchuk's partials and CPython's final
    half-even correction, step for step."""
    n = 0
    for t in range(k):
        x = term(vals, a, t, i_ptr, j_ptr, by_j)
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


def rounded(s: float, e: float, bound: float) -> tuple[float, bool]:
    """(r, certain): r = s + e rounded, and whether r is the exact sum S rounded, knowing
    |S - (s + e)| ≤ ``bound``.

    With bound 0, s + e is S and r its one rounding. Otherwise r is S rounded if S lies
    strictly within half the gap to r's neighbours (toward zero the gap halves at a power of
    two), as ``math.fsum`` decides it; the gap comes from Rump's branch-free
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


def exact_sum(vals: F64, a: int, k: int, i_ptr: I64, j_ptr: I64, by_j: I64,
              partials: F64) -> float:
    """The fallback of :func:`force_sums`: a TwoSum cascade two deep (s, the exact errors of its
    additions summed in e, and the magnitudes of the exact errors of e's additions, so
    |S - (s + e)| ≤ lost); it decides where Sum2's bound could not, which is where the exact
    sum sits on a rounding tie (coarse terms, little cancellation: nothing is lost then).
    Else :func:`_fsum`."""
    s, e, lost = 0.0, 0.0, 0.0
    for t in range(k):
        v = term(vals, a, t, i_ptr, j_ptr, by_j)
        r = s + v
        z = r - s
        u = (s - (r - z)) + (v - z)
        s = r
        r = e + u
        z = r - e
        lost += abs((e - (r - z)) + (u - z))
        e = r
    g, ok = rounded(s, e, 2.0 * lost)
    return g if ok else fsum_terms(vals, a, k, i_ptr, j_ptr, by_j, partials)


def _add(s: float, e: float, m: float, v: float) -> tuple[float, float, float]:
    """One step of Sum2: s + v by TwoSum, its exact error added to e, |v| to m."""
    r = s + v
    z = r - s
    return r, e + ((s - (r - z)) + (v - z)), m + abs(v)


def force_sums(fx: F64, fy: F64, a: int, i_ptr: I64, j_ptr: I64, by_j: I64,
         ) -> tuple[float, float, float, float, float, float]:
    """Sum2, the TwoSum cascade of Ogita, Rump and Oishi, over robot a's x- and y-terms:
    (s_x, e_x, Σ|v_x|, s_y, e_y, Σ|v_y|), where |S - (s + e)| ≤ γ²_{k-1} Σ|v| for k terms."""
    sx, ex, mx, sy, ey, my = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    for p in range(i_ptr[a], i_ptr[a + 1]):
        sx, ex, mx = _add(sx, ex, mx, fx[p])
        sy, ey, my = _add(sy, ey, my, fy[p])
    for q in range(j_ptr[a], j_ptr[a + 1]):
        p = by_j[q]
        sx, ex, mx = _add(sx, ex, mx, -fx[p])
        sy, ey, my = _add(sy, ey, my, -fy[p])
    return sx, ex, mx, sy, ey, my
