"""The researcher's API: load a config, run it (``swarm sim`` or ``swarm up``), read a run
back, plot it — from Python, a notebook or a script. Documented in ``docs/python.md``, whose
examples run as tests.

>>> import swarmlab as sl
>>> run = sl.sim(sl.load("configs/one_leader.toml", set={"run.duration": 2}))
>>> figures = sl.plot(run, unit="m")

Everything here is the command line's own code called directly: a config is validated exactly
as ``swarm check`` validates the file, a run is the same trajectory ``swarm sim -o`` writes,
``up`` is ``swarm up`` (real processes over Zenoh), a figure is ``swarm plot``'s.
"""

from __future__ import annotations

from runlog.figures import (
    FigureError,
    distance_figure,
    orientation_figure,
    potential_figure,
    tracking_figure,
    trajectory_figure,
)
from swarm.analysis.metrics import Summary
from swarm.config.model import Config, ConfigError
from swarm.sim.trajectory import Trajectory

from .animation import animate
from .runs import Run, RunError, load, plot, read, sim, up

__all__ = [
    "Config",
    "ConfigError",
    "FigureError",
    "Run",
    "RunError",
    "Summary",
    "Trajectory",
    "animate",
    "distance_figure",
    "load",
    "orientation_figure",
    "plot",
    "potential_figure",
    "read",
    "sim",
    "tracking_figure",
    "trajectory_figure",
    "up",
]
