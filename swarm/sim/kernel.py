"""The fast sim's tick loop, compiled with numba from the law's own plain-float functions.

There is no second spelling of the law here: :func:`_run` calls, per neighbour pair,
:func:`swarm.law.gradient.pair_force` (eq. (4) with (28)-(29)) and, per robot,
:func:`swarm.law.obstacles.with_obstacles` (the obstacles' terms),
:func:`swarm.law.control.steer` (eqs. (5)-(7), (16)-(22)), with ``[safety]``
:func:`swarm.law.safety.barrier_row` per neighbour (in id order),
:func:`swarm.law.safety.obstacle_row` per obstacle and :func:`swarm.law.safety.filter_rows`,
:func:`swarm.law.control.wheel_command` (the inverse of eq. (2)),
:func:`swarm.law.physics.robot_step` (the wheels' actuation, eq. (2), the exact arc of eq. (1)),
:func:`swarm.law.sensing.sensed_pose` (the readings) — the very functions the agent
process and ``swarm sim --exact`` run, compiled by :func:`compiled` from their own code, with the
same :class:`swarm.law.params.LawParams`. Each robot's Σ_j is :mod:`swarm.sim.sums`'
exactly-``math.fsum`` sum. Its arguments are a few named tuples, which numba takes as they
are: what it fills (:class:`Tracks`), the neighbour list (:class:`Pairs`), the virtual
leaders (:class:`Leaders`), the readings (:class:`swarm.law.sensing.Readings`), the wheels'
state (:class:`Wheels`) and the law's parameters. The virtual leaders' references come made
(:func:`swarm.sim.references.leader_references`, the leader process's own function).

Why the result is the per-robot path's to the bit, on any CPU: the law uses +, -, *, /,
sqrt, min, max (correctly rounded everywhere) and ``math``'s sin, cos, atan2, which numba
compiles to calls of the same C library functions CPython's ``math`` calls; numba compiles
without fast-math (no reassociation, no fused multiply-add), and with Intel's SVML switched
off (:data:`_NO_SVML`: SVML's vector sin/cos are not the C library's). ``math.fmod`` (in
:func:`swarm.law.control.wrap`), which numba lacks, is given to it as ``np.fmod``, exact like
every fmod. ``tests/swarm/sim/test_exactness.py`` checks the construction, with numpy's
transcendental functions made to raise.

The compiled code is cached (``swarm/__pycache__/law-<digest>``), so only the first run on
a machine pays the compilation (a few seconds). numba checks only the file a function is in
to know its cache is stale, not the files of what it calls; the digest of every law module's
source in the cache's path makes any change to the law a fresh compilation.
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
import sys
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from swarm.law import (
    actuation,
    control,
    gradient,
    kinematics,
    obstacles,
    params,
    physics,
    safety,
    sensing,
    wheels,
)
from swarm.law.control import NO_REFERENCE, Reference, steer, wheel_command
from swarm.law.gradient import pair_force
from swarm.law.obstacles import with_obstacles
from swarm.law.params import LawParams, Obstacles, Safety
from swarm.law.physics import robot_step, wheel_step
from swarm.law.safety import barrier_row, filter_rows, obstacle_row
from swarm.law.sensing import Readings, sensed_pose
from swarm.sim import sums
from swarm.sim.sums import exact_sum, force_sums, rounded

__all__ = ["Leaders", "Pairs", "Tracks", "Wheels", "compiled", "kernel"]

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]
I8 = NDArray[np.int8]

_NO_SVML = "NUMBA_DISABLE_INTEL_SVML"
_LAW = frozenset(m.__name__ for m in (actuation, control, gradient, kinematics, obstacles,
                                      params, physics, safety, sensing, sums, wheels))


def _law_digest() -> str:
    """A digest of the source of every module compiled into the kernel."""
    h = hashlib.sha256()
    for name in sorted(_LAW | {__name__}):
        h.update(Path(str(sys.modules[name].__file__)).read_bytes())
    return h.hexdigest()[:16]


class Tracks(NamedTuple):
    """What the loop fills tick by tick: the run's arrays (row 0 of each pose array given)."""

    poses: F64
    """(steps + 1, N, 3): the true poses."""
    sensed: F64
    """(steps + 1, N, 3): the readings (``poses`` itself when nothing senses)."""
    u: F64
    """(steps, N): the u applied over each tick."""
    omega: F64
    """(steps, N): the ω applied over each tick."""
    leaders: F64
    """(steps + 1, M, 3): the virtual leaders' poses (given: :mod:`swarm.law.paths`)."""
    safety: I8
    """(steps, N) with ``[safety]``: the filter's verdict on each command (else unused)."""


class Leaders(NamedTuple):
    """The virtual leaders' references (their poses are :class:`Tracks`' ``leaders``)."""

    u: F64
    """(steps + 1, M): each leader's u_rlv at each tick."""
    omega: F64
    """(steps + 1, M): each leader's ω_rlv at each tick."""
    of: I64
    """(N,): the leader each robot follows, or -1."""


class Pairs(NamedTuple):
    """The Verlet list: unordered candidate pairs (first[p], second[p]) sorted by first, robot
    a's pairs as the first member at p in [i_ptr[a], i_ptr[a + 1]), as the second at by_j[t]
    for t in [j_ptr[a], j_ptr[a + 1]); stale once a reading is farther than √limit2 from its
    ``anchor`` (N, 2)."""

    first: I64
    second: I64
    i_ptr: I64
    j_ptr: I64
    by_j: I64
    anchor: F64
    limit2: float


class Wheels(NamedTuple):
    """The wheels' state (:mod:`swarm.law.actuation`)."""

    lagged: F64
    """(N, 2): the wheels' lagged speeds, advanced in place."""
    slip: F64
    """(steps, N, 2): the slip draws (read only when the wheels slip)."""


def _run(k: int, k_end: int, out: Tracks, pairs: Pairs, leaders: Leaders,
         readings: Readings, wheels: Wheels, law: LawParams) -> int:
    """Advance ``out``'s poses from tick k up to ``k_end`` (the leaders' are given), filling
    the applied u, ω and, when ``readings.senses``, the readings; stop early, returning the
    tick, when a robot's reading has moved out of the ``pairs``' reach (the list is then
    stale).

    Realism (:mod:`swarm.law.sensing`, :mod:`swarm.law.actuation`): tick k's readings are the
    true poses of tick ``readings.source[k]`` plus frame ``readings.frame[k]``'s noise; when the
    wheels have a term (``law.actuation``), :func:`robot_step` with the ``wheels``' state,
    else :func:`wheel_step` (what robot_step is without a term, one call fewer). The law is
    evaluated at the readings and moves the true poses.
    """
    poses, sensed, u_out, w_out, lead = out.poses, out.sensed, out.u, out.omega, out.leaders
    first, second, i_ptr, j_ptr, by_j = (pairs.first, pairs.second, pairs.i_ptr, pairs.j_ptr,
                                         pairs.by_j)
    anchor, limit2 = pairs.anchor, pairs.limit2
    lu, lw, leader_of = leaders.u, leaders.omega, leaders.of
    senses, source, frame, noise = (readings.senses, readings.source, readings.frame,
                                    readings.noise)
    lagged, slip = wheels.lagged, wheels.slip
    f, gains, b, act, sf = law.field, law.gains, law.body, law.actuation, law.safety
    actuates = act.lags or act.quantum > 0.0 or act.slips
    n, npairs = poses.shape[1], len(first)
    fx_p, fy_p = np.empty(npairs), np.empty(npairs)
    obs = law.obstacles
    rows = np.empty((3, n + len(obs.radius) + 4))  # the safety filter's a_1, a_2, b
    partials = np.empty(64)  # fsum's partials: non-overlapping doubles, at most ~40
    while k < k_end:
        truth = poses[k]
        q = truth
        if senses:
            q = sensed[k]
            seen, e = poses[source[k]], noise[frame[k]]
            for a in range(n):
                q[a, 0], q[a, 1], q[a, 2] = sensed_pose(seen[a, 0], seen[a, 1], seen[a, 2],
                                                        e[a, 0], e[a, 1], e[a, 2])
        for a in range(n):
            ex, ey = q[a, 0] - anchor[a, 0], q[a, 1] - anchor[a, 1]
            if ex * ex + ey * ey > limit2:
                return k
        # Eq. (4)'s term of each candidate pair, once: that of b on a; a's on b is its negation.
        for p in range(npairs):
            a, c = first[p], second[p]
            fx_p[p], fy_p[p], _, _ = pair_force(q[a, 0] - q[c, 0], q[a, 1] - q[c, 1], f)
        nxt = poses[k + 1]
        for a in range(n):
            # Σ_j, exactly math.fsum's result as in the per-robot path: Sum2, certified by
            # its error bound (4 γ²_{k-1} Σ|v| here) where it can be, else exact_sum.
            sx, ex, mx, sy, ey, my = force_sums(fx_p, fy_p, a, i_ptr, j_ptr, by_j)
            terms = i_ptr[a + 1] - i_ptr[a] + j_ptr[a + 1] - j_ptr[a]
            kk = float(terms) * float(terms) * 2.0**-104
            gx, ok = rounded(sx, ex, kk * mx)
            if not ok:
                gx = exact_sum(fx_p, a, terms, i_ptr, j_ptr, by_j, partials)
            gy, ok = rounded(sy, ey, kk * my)
            if not ok:
                gy = exact_sum(fy_p, a, terms, i_ptr, j_ptr, by_j, partials)
            x, y, th = q[a, 0], q[a, 1], q[a, 2]
            gx, gy = with_obstacles(x, y, gx, gy, law.obstacles)
            lv = leader_of[a]
            ref = NO_REFERENCE
            if lv >= 0:
                ref = Reference(lead[k, lv, 0], lead[k, lv, 1], lead[k, lv, 2], lu[k, lv],
                                lw[k, lv])
            u, omega, _ = steer(x, y, th, gx, gy, lv >= 0, ref, gains)
            if sf.on:
                nrows = _barrier_rows(a, q, first, second, i_ptr, j_ptr, by_j, rows, sf, obs)
                u, omega, out.safety[k, a] = filter_rows(u, omega, rows[0], rows[1], rows[2],
                                                         nrows, sf, b)
            wl, wr = wheel_command(u, omega, b)
            if actuates:
                s_l, s_r = (slip[k, a, 0], slip[k, a, 1]) if act.slips else (0.0, 0.0)
                (nxt[a, 0], nxt[a, 1], nxt[a, 2], u_out[k, a], w_out[k, a], lagged[a, 0],
                 lagged[a, 1]) = robot_step(truth[a, 0], truth[a, 1], truth[a, 2], wl, wr,
                                            lagged[a, 0], lagged[a, 1], s_l, s_r, b, act)
            else:  # robot_step without a term: the saturated command, exactly
                nxt[a, 0], nxt[a, 1], nxt[a, 2], u_out[k, a], w_out[k, a] = wheel_step(
                    truth[a, 0], truth[a, 1], truth[a, 2], wl, wr, b)
        k += 1
    return k


def _barrier_rows(a: int, q: F64, first: I64, second: I64, i_ptr: I64, j_ptr: I64, by_j: I64,
                  rows: F64, sf: Safety, obs: Obstacles) -> int:
    """Robot a's safety rows (:func:`swarm.law.safety.barrier_row`) from its candidates, in
    id order as the agent gives its peers: the pairs with a second (their firsts ascending,
    as the pairs are sorted) merged with those with a first (their seconds ascending); then
    the obstacles' (:func:`swarm.law.safety.obstacle_row`), in order; the count of rows
    written."""
    x, y = q[a, 0], q[a, 1]
    s, c = math.sin(q[a, 2]), math.cos(q[a, 2])
    t, t_end, p, p_end = j_ptr[a], j_ptr[a + 1], i_ptr[a], i_ptr[a + 1]
    count = 0
    while t < t_end or p < p_end:
        if p >= p_end or (t < t_end and first[by_j[t]] < second[p]):
            j = first[by_j[t]]
            t += 1
        else:
            j = second[p]
            p += 1
        r1, r2, rb, binds = barrier_row(x, y, s, c, q[j, 0], q[j, 1], q[j, 2], sf)
        if binds:
            rows[0, count], rows[1, count], rows[2, count] = r1, r2, rb
            count += 1
    for j in range(len(obs.radius)):
        r1, r2, rb, binds = obstacle_row(x, y, s, c, j, obs, sf)
        if binds:
            rows[0, count], rows[1, count], rows[2, count] = r1, r2, rb
            count += 1
    return count


@functools.cache
def _numba() -> Any:
    """numba, imported with SVML off (it reads the setting once, at import)."""
    os.environ[_NO_SVML] = "1"
    import numba
    from numba.extending import overload

    config: Any = numba.config
    if config.USING_SVML:
        raise RuntimeError(f"numba was imported before {__name__} with Intel SVML on: its vector "
                           f"sin/cos are not the C library's; set {_NO_SVML}=1")

    base = config.CACHE_DIR or str(Path(__file__).parent / "__pycache__")
    config.CACHE_DIR = str(Path(base) / f"law-{_law_digest()}")

    @overload(math.fmod)
    def _fmod(x: Any, y: Any) -> Callable[[Any, Any], float]:
        def fmod(x: Any, y: Any) -> float:  # numba wants the typing's parameters, annotations too
            return np.fmod(x, y)
        return fmod

    return numba


@functools.cache
def compiled(fn: Callable[..., Any]) -> Any:
    """``fn`` compiled by numba from its own code, the law functions it calls compiled
    likewise (numba calls only compiled functions, so each callee's name is bound to its
    compiled self for this compilation; the Python functions stay as they are)."""
    callees = {name: compiled(g) for name in fn.__code__.co_names
               if isinstance(g := fn.__globals__.get(name), types.FunctionType)
               and g.__module__ in _LAW | {__name__}}
    code = fn if not callees else types.FunctionType(
        fn.__code__, {**fn.__globals__, **callees}, fn.__name__, fn.__defaults__)
    return _numba().njit(cache=True, nogil=True)(code)


def kernel() -> Callable[..., int]:
    """The compiled tick loop, :func:`_run`."""
    return compiled(_run)
