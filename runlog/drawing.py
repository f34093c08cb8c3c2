"""What the figures and the animation share in drawing a run: its lengths converted to a unit
(:func:`unit_factor`), a robot's triangle, the sample at a time, the bonded pairs; and the
one-line :class:`FigureError`."""

from __future__ import annotations

import numpy as np

from swarm.analysis.metrics import BOND_FACTOR
from swarm.config.model import metres_per_unit
from swarm.sim.neighbours import pairs_within
from swarm.sim.trajectory import Trajectory

__all__ = ["FigureError", "bonded_pairs", "robot_triangle", "sample_at", "unit_factor"]


class FigureError(ValueError):
    """A figure that cannot be drawn as asked (an unknown unit, no such time); one line."""


def unit_factor(traj: Trajectory, unit: str | None) -> float:
    """How many ``unit`` one of the run's length unit is (cm → m: 0.01); 1 for None.

    Raises FigureError for a unit :func:`swarm.config.model.metres_per_unit` does not know."""
    if unit is None:
        return 1.0
    to, have = metres_per_unit(unit), metres_per_unit(traj.config.run.length_unit)
    if to is None:
        raise FigureError(f"unit {unit!r}: not a length unit (one of m, cm, mm, um, dm, km, in, "
                          "ft, or their names)")
    if have is None:
        raise FigureError(f"the run's length unit {traj.config.run.length_unit!r} is unknown, "
                          "so it cannot be converted")
    return have / to


def robot_triangle(x: float, y: float, theta: float, size: float) -> np.ndarray:
    """The corners of a robot's triangle: its apex ``size`` ahead along its heading R(θ) =
    [−sin θ, cos θ] of eq. (1) (θ = 0 along +y), its base behind, 0.8 ``size`` wide."""
    hx, hy = -np.sin(theta), np.cos(theta)
    nx, ny = hy, -hx  # R_n of eq. (18): the heading turned −90°
    bx, by = x - 0.5 * size * hx, y - 0.5 * size * hy
    w = 0.4 * size
    return np.array([[x + size * hx, y + size * hy], [bx + w * nx, by + w * ny],
                     [bx - w * nx, by - w * ny]])


def sample_at(traj: Trajectory, t: float) -> int:
    """The sample nearest to time ``t``; FigureError outside the run."""
    if not traj.t[0] - 1e-9 <= t <= traj.t[-1] + 1e-9:
        raise FigureError(f"snapshot at t = {t:g} s: outside the run ({traj.t[0]:g} to "
                          f"{traj.t[-1]:g} s)")
    return int(np.argmin(np.abs(traj.t - t)))


def bonded_pairs(traj: Trajectory, k: int = -1) -> list[tuple[int, int]]:
    """The bonded pairs (columns) at sample ``k``: closer than BOND_FACTOR r_d, as the summary
    counts them."""
    a, b = pairs_within(traj.poses[k, :, :2], BOND_FACTOR * traj.config.potential.r_d)
    return list(zip(a.tolist(), b.tolist(), strict=True))
