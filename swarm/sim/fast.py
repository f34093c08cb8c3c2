"""The fast ``swarm sim``: every robot's control step of a tick in one compiled loop.

The same functions as the per-robot path (:func:`swarm.law.control.control_step` per robot, the
reference, ``swarm sim --exact``), compiled by :mod:`swarm.sim.kernel`, over a spatial neighbour
search (:class:`swarm.sim.neighbours.VerletList`: a sorted-cell search for R_s + skin, redone only
when a robot has moved 0.45 skin) instead of every robot asking about every other. Each
unordered candidate pair's term of eq. (4) is evaluated once (that of i on j is exactly the
negation of j's on i), each robot's sum is exactly ``math.fsum``'s (:mod:`swarm.sim.sums`), so the
order in which the search lists the pairs cannot matter, and a candidate beyond R_s adds
exactly nothing (:func:`swarm.law.gradient.pair_force`). So the two paths agree to the bit, on
any CPU (``tests/swarm/sim/test_fast.py``, ``tests/swarm/sim/test_exactness.py``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import cast

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from swarm.config.model import Config
from swarm.law.actuation import slip_draws
from swarm.law.params import LawParams
from swarm.law.sensing import Readings, readings, sensed_pose
from swarm.sim.kernel import Leaders, Pairs, Tracks, Wheels, kernel
from swarm.sim.neighbours import VerletList
from swarm.sim.trajectory import Trajectory

__all__ = ["SKIN", "simulate_fast"]

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

# Skin of the Verlet list, relative to R_s: candidates within 1.1 R_s (21 % more pairs than
# the neighbours themselves), rebuilt after a robot has moved 0.045 R_s (22.5 cm of the paper
# configs, 32 ticks at their top speed).
SKIN = 0.1


def _readings(poses: F64, seen: Readings, k: int) -> list[tuple[float, float, float]]:
    """Tick k's readings of the true ``poses`` (the kernel's :func:`sensed_pose` loop)."""
    noise = seen.noise[seen.frame[k]].tolist()
    return [sensed_pose(*q, *e) for q, e in zip(poses[seen.source[k]].tolist(), noise,
                                                  strict=True)]


def _floats(v: Sequence[float]) -> Sequence[float]:
    """A tuple of floats as the array the compiled loop indexes alike."""
    return cast("Sequence[float]", np.asarray(v, dtype=float).reshape(-1))


def simulate_fast(
    cfg: Config, law: LawParams, q0: F64, leaders: F64, lu: F64, lw: F64, follower_rows: I64,
    *, progress: bool = False,
) -> Trajectory:
    """The closed loop of all robots under ``law`` (``LawParams.of(cfg)``): the ticks between
    two rebuilds of the neighbour list in :mod:`swarm.sim.kernel`'s compiled loop.

    ``q0`` (n, 3) start poses in id order; ``leaders`` (steps + 1, m, 3), ``lu``, ``lw``
    (steps + 1, m) the virtual leaders' references in id order
    (:func:`swarm.sim.references.leader_references`) and ``follower_rows`` (m,) the row of
    each one's follower.
    """
    run = kernel()
    o = law.obstacles  # the compiled loop takes them as arrays (an empty tuple has no type)
    law = law._replace(obstacles=o._replace(
        ax=_floats(o.ax), ay=_floats(o.ay), bx=_floats(o.bx), by=_floats(o.by),
        radius=_floats(o.radius)))
    n, steps = len(cfg.robot_ids), cfg.steps
    poses = np.empty((steps + 1, n, 3))
    poses[0] = q0
    seen = readings(cfg)
    sensed = poses
    if seen.senses:  # the readings, as the kernel makes them; tick 0's for the first list
        sensed = np.empty_like(poses)
        sensed[0] = _readings(poses, seen, 0)
    verdicts = np.zeros((steps, n) if law.safety.on else (0, 0), dtype=np.int8)
    out = Tracks(poses, sensed, np.empty((steps, n)), np.empty((steps, n)), leaders, verdicts)
    leader_of = np.full(n, -1, dtype=np.int64)
    leader_of[follower_rows] = np.arange(len(follower_rows))
    lead = Leaders(np.asarray(lu, dtype=float), np.asarray(lw, dtype=float), leader_of)
    wheels = Wheels(np.zeros((n, 2)), slip_draws(cfg))
    near = VerletList(cfg.potential.R_s, SKIN * cfg.potential.R_s)
    robots = np.arange(n + 1)
    with tqdm(total=steps, desc="sim", unit="tick", disable=not progress, leave=False) as bar:
        k = 0
        while k < steps:
            i, j = near.rebuild(sensed[k, :, :2])
            anchor = near.anchor
            assert anchor is not None
            by_j = np.argsort(j, kind="stable")
            pairs = Pairs(i, j, np.searchsorted(i, robots), np.searchsorted(j[by_j], robots),
                          by_j, anchor, near.limit2)
            done = run(k, steps, out, pairs, lead, seen, wheels, law)
            bar.update(done - k)
            k = done
    if seen.senses:  # the last tick's readings (the loop reads them up to the tick before)
        sensed[steps] = _readings(poses, seen, steps)
    return Trajectory.of_run(cfg, poses, out.u, out.omega, leaders, sensed, verdicts)
