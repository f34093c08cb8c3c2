"""Every virtual leader's references of a run as arrays, made by :func:`swarm.law.paths.references`.

What both sims read (the fast one's compiled loop takes them as they are): the very floats
the leader process publishes tick by tick, so a lockstep run's references are these.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray

from swarm.config.model import Config
from swarm.law.paths import courses, references

__all__ = ["leader_references"]

F64 = NDArray[np.float64]


def leader_references(cfg: Config, steps: int | None = None, dt: float | None = None
                      ) -> tuple[F64, F64, F64]:
    """Poses (steps + 1, M, 3), u_rlv and ω_rlv (steps + 1, M) of the leaders in id order,
    at ticks 0..steps of ``dt`` (default: the run's)."""
    steps = cfg.steps if steps is None else steps
    dt = cfg.run.dt if dt is None else dt
    out = np.empty((steps + 1, len(cfg.leaders), 5))
    for m, course in enumerate(courses(cfg)):
        ticks = itertools.islice(references(course, dt), steps + 1)
        out[:, m, :] = np.fromiter(itertools.chain.from_iterable(ticks), dtype=float,
                                   count=5 * (steps + 1)).reshape(steps + 1, 5)
    return out[:, :, :3].copy(), out[:, :, 3].copy(), out[:, :, 4].copy()
