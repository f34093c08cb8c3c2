"""``swarm animate`` from Python: a run (or its trajectory) as an MP4 or a GIF."""

from __future__ import annotations

from pathlib import Path

from runlog.animation import animate as _animate
from swarm.sim.trajectory import Trajectory

from .runs import Run

__all__ = ["animate"]


def animate(run: Run | Trajectory, path: str | Path, *, speed: float = 1.0, fps: float = 25.0,
            unit: str | None = None, progress: bool = False) -> Path:
    """Write ``run`` as ``path`` (``.mp4`` or ``.gif``), ``speed`` sim seconds per video second,
    as ``swarm animate`` does (:func:`runlog.animation.animate`); the path."""
    traj = run.trajectory if isinstance(run, Run) else run
    return _animate(traj, path, speed=speed, fps=fps, unit=unit, progress=progress)
