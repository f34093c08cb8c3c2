"""How close the robots came to the config's obstacles, for the summary.

A robot's clearance is the distance from its centre to an obstacle's surface (the segment's
distance minus the radius, :mod:`swarm.config.obstacles`); a *contact* is a robot's centre
entering an obstacle (its clearance going from > 0 to <= 0), the world's ``obstacle_contact``
event. Over arrays (not on any bit-equal path).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel

from swarm.config.model import Config
from swarm.sim.references import leader_references

__all__ = ["ObstacleSummary", "clearances", "leaders_through_obstacles", "obstacle_summary"]

_PATH_SAMPLES = 20_000
"""Points of each leader's path :func:`leaders_through_obstacles` looks at, at most."""


@dataclass(frozen=True)
class ObstacleSummary:
    clearance: float
    """The smallest distance of a robot's centre to an obstacle's surface (< 0: inside)."""
    robot: int
    obstacle: int
    """Its index in ``[[obstacles]]``."""
    time: float
    contacts: int
    """Entries of a robot's centre into an obstacle, over the run."""


def clearances(cfg: Config, poses: np.ndarray) -> np.ndarray:
    """(ticks, robots, obstacles): each robot's centre's distance to each obstacle's surface."""
    x, y = poses[..., 0, None], poses[..., 1, None]
    seg = np.array([ob.segment for ob in cfg.obstacles], dtype=float).reshape(-1, 4)
    ax, ay, bx, by = seg.T
    dx, dy = bx - ax, by - ay
    den = dx * dx + dy * dy
    s = np.divide((x - ax) * dx + (y - ay) * dy, den, out=np.zeros(np.broadcast(x, ax).shape),
                  where=den > 0)
    s = np.clip(s, 0.0, 1.0)
    radius = np.array([ob.radius for ob in cfg.obstacles], dtype=float)
    ex, ey = x - (ax + s * dx), y - (ay + s * dy)
    return np.sqrt(ex * ex + ey * ey) - radius  # sqrt: correctly rounded on every CPU


def obstacle_summary(cfg: Config, t: np.ndarray, poses: np.ndarray, ids: list[int]
                     ) -> ObstacleSummary | None:
    """The closest approach and the contacts of a run's ``poses`` (None: no obstacle)."""
    if not cfg.obstacles:
        return None
    c = clearances(cfg, poses)
    k, i, o = np.unravel_index(int(np.argmin(c)), c.shape)
    inside = c <= 0
    contacts = int(np.count_nonzero(inside[1:] & ~inside[:-1]) + np.count_nonzero(inside[0]))
    return ObstacleSummary(float(c[k, i, o]), ids[int(i)], int(o), float(t[k]), contacts)


def leaders_through_obstacles(cfg: Config) -> list[str]:
    """One line per leader whose path runs through an obstacle (where its follower cannot
    follow: the obstacle term keeps the robot out, and the leader does not avoid obstacles),
    from its path sampled at most :data:`_PATH_SAMPLES` times (a warning, not exact)."""
    driven = [(k, lv) for k, lv in enumerate(cfg.leaders) if lv.steer is None]
    if not cfg.obstacles or not driven:
        return []
    steps = min(cfg.steps, _PATH_SAMPLES)
    dt = cfg.run.duration / steps
    only = BaseModel.model_copy(cfg, update={"leaders": [lv for _, lv in driven]})
    order = sorted(range(len(driven)), key=lambda m: driven[m][1].id)  # references: id order
    poses = leader_references(only, steps, dt)[0]
    c = clearances(cfg, poses)
    lines = []
    for col, m in enumerate(order):
        inside = np.argwhere(c[:, col, :] <= 0)
        if len(inside):
            k, o = inside[0]
            lines.append(f"leaders[{driven[m][0]}]: its path runs through obstacles[{o}] (at "
                         f"t = {k * dt:.1f} s): its follower cannot follow it there (the "
                         "leader does not avoid obstacles)")
    return lines
