"""Configs loaded with overrides, runs made (``swarm sim``, ``swarm up``) or read back, and
their figures: the functions :mod:`swarmlab` exports."""

from __future__ import annotations

import dataclasses
import functools
import re
import subprocess
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from runlog.figures import all_figures
from runlog.logfile import LogError
from runlog.plot import load_run
from swarm.analysis.metrics import Summary, format_summary, summarize
from swarm.config.model import Config, ConfigError, read_config
from swarm.config.overrides import Override, OverrideError, overrides_of
from swarm.sim.run import simulate
from swarm.sim.trajectory import Trajectory

__all__ = ["Run", "RunError", "load", "plot", "read", "sim", "up"]

Settings = Mapping[str, Any] | Iterable[str] | None
"""Config fields to set: ``{"formation.k_a": 1.0, "robots[0].start": [0, 0, 0]}``, or the
command line's ``["formation.k_a=1"]``."""


class RunError(RuntimeError):
    """A run that could not be made or read (``swarm up`` failed, a file that is no run);
    the message says why, in the command line's words."""


@dataclass(frozen=True)
class Run:
    """A run: its trajectory (the arrays of ``swarm sim -o``'s ``.npz``), where it came from,
    and its summary (what ``swarm sim`` prints), computed when first asked for."""

    trajectory: Trajectory
    source: Path | None = None
    """The file it was read from (a log or an ``.npz``); None for a run made in memory."""
    directory: Path | None = None
    """``swarm up``'s run directory (its ``log.mcap``, ``trajectory.npz``, roles' logs)."""

    @property
    def config(self) -> Config:
        """The validated config the run ran (overrides included)."""
        return self.trajectory.config

    @functools.cached_property
    def summary(self) -> Summary:
        """The band, collisions, tracking and Theorem 1's residuals (:func:`summarize`)."""
        return summarize(self.trajectory)

    def save(self, path: str | Path) -> Path:
        """Write the trajectory as ``swarm sim -o`` does (whole or not at all)."""
        self.trajectory.save(path)
        return Path(path)

    def __str__(self) -> str:
        return format_summary(self.summary)


def _overrides(settings: Settings, seed: int | None, duration: float | None) -> list[Override]:
    """ConfigError (one line) for a malformed setting or a path set twice."""
    given: Iterable[str | Override] = (
        [Override(str(k), v) for k, v in settings.items()] if isinstance(settings, Mapping)
        else settings or ())
    try:
        return overrides_of(given, seed=seed, duration=duration)
    except OverrideError as err:
        raise ConfigError([f"--set {err}"]) from None


def load(path: str | Path, *, set: Settings = None, seed: int | None = None,
         duration: float | None = None) -> Config:
    """The config file at ``path`` with ``set`` (dotted paths to values), ``seed``
    (``run.seed``) and ``duration`` (``run.duration``) applied, validated exactly as ``swarm
    check --set`` validates it. Raises :class:`~swarm.config.model.ConfigError`, one line per
    problem in ``.problems``.

    A loaded config is immutable; ``cfg.updated({"potential.c": 30})`` (or pydantic's
    ``cfg.model_copy(update=...)``, which here validates too) gives a checked variant."""
    return read_config(path, overrides=_overrides(set, seed, duration))[0]


def sim(config: Config | str | Path, *, set: Settings = None, seed: int | None = None,
        duration: float | None = None, exact: bool = False, progress: bool = False) -> Run:
    """``swarm sim``: the whole closed loop in this process (the compiled path; ``exact``:
    the per-robot reference path, what a lockstep ``up`` equals bit for bit). ``config`` is a
    loaded config or a file (then ``set``, ``seed``, ``duration`` apply, as in :func:`load`,
    and are recorded in the trajectory)."""
    if isinstance(config, Config):
        if set is not None or seed is not None or duration is not None:
            raise TypeError("set, seed, duration: with a config file; a loaded Config is "
                            "changed with Config.updated")
        return Run(simulate(config, progress=progress, exact=exact))
    overrides = _overrides(set, seed, duration)
    cfg = read_config(config, overrides=overrides)[0]
    traj = simulate(cfg, progress=progress, exact=exact)
    return Run(dataclasses.replace(traj, overrides=tuple(o.text for o in overrides)))


def up(config: str | Path, *, set: Settings = None, seed: int | None = None,
       duration: float | None = None, out: str | Path | None = None, record: bool = True,
       timeout: float | None = None, args: Sequence[str] = ()) -> Run:
    """``swarm up``: every role its own OS process over Zenoh, as the command line runs them
    (the command's output is captured); the run read back from its directory (``out``, else
    ``runs/<config>-<run id>``). ``args``: more of ``swarm up``'s options (``--run-id``,
    ``--live`` ...). The config is validated here first (ConfigError); a run that fails
    raises :class:`RunError` with the command's last lines."""
    load(config, set=set, seed=seed, duration=duration)
    cmd = [sys.executable, "-m", "launcher.cli", "up", str(config), "--no-progress", *args]
    cmd += [a for o in _overrides(set, seed, duration) for a in ("--set", o.text)]
    cmd += [] if out is None else ["--out", str(out)]
    cmd += [] if record else ["--no-record"]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                              stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        raise RunError(f"swarm up {config}: not done within {timeout:g} s") from None
    where = re.search(r"(?m)^trajectories: (.+)$", done.stdout)
    if done.returncode != 0 or where is None:
        tail = "\n".join((done.stdout + done.stderr).strip().splitlines()[-5:])
        raise RunError(f"swarm up {config}: exit {done.returncode}\n{tail}")
    path = Path(where.group(1).strip())
    return Run(Trajectory.load(path), source=path, directory=path.parent)


def read(path: str | Path) -> Run:
    """A run back from its log (MCAP), its trajectory (``.npz``) or its run directory, as
    ``swarm plot`` reads it; RunError (one line) for anything else."""
    try:
        loaded = load_run(path)
    except LogError as err:
        raise RunError(str(err)) from None
    p = Path(path)
    return Run(loaded.trajectory, source=loaded.source, directory=p if p.is_dir() else None)


def _trajectory(run: Run | Trajectory) -> Trajectory:
    return run.trajectory if isinstance(run, Run) else run


def plot(runs: Run | Trajectory | Sequence[Run | Trajectory], *,
         labels: Sequence[str] | None = None, unit: str | None = None, size: str = "screen",
         snapshots: Sequence[float] = (), pairs: str = "bonded") -> dict[str, Figure]:
    """Every figure of ``swarm plot`` for one run or several overlaid, by name
    (``trajectories``, ``distances``, ``potential``, ``tracking``, ``orientation``): matplotlib
    Figures, the caller's backend untouched (``fig.savefig(...)`` writes one; in a notebook
    they show as the cell's value). ``unit`` converts every length (``"m"``)."""
    many = runs if isinstance(runs, Sequence) else [runs]
    return all_figures([_trajectory(r) for r in many], labels=labels, unit=unit, size=size,
                       snapshots=snapshots, pairs=pairs)
