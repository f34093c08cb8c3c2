"""``swarm plot`` (and ``swarm log plot``): a run's figures (:mod:`runlog.figures`) as files.

A run is named by its log (MCAP), its trajectory (a ``swarm sim`` or ``swarm up`` ``.npz``) or
its run directory (``runs/<config>-<run id>/``: the log, else the trajectory); what it is is
read from the file's first bytes, not its name. Figures are PNG, PDF or SVG.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from matplotlib.figure import Figure

from swarm.sim.trajectory import NotATrajectory, Trajectory

from .logfile import RUN_LOG, LogError, LogReadout, read_log
from .metadata import TIMING
from .topics import TIMING_TOPIC, CommandTiming, trajectory_topic

__all__ = ["FORMATS", "LoadedRun", "load_run", "write_figures"]

FORMATS = ("png", "pdf", "svg")
_RUN_TRAJECTORY = "trajectory.npz"
_MCAP_MAGIC = b"\x89MCAP"
_ZIP_MAGIC = b"PK\x03\x04"


@dataclass(frozen=True)
class LoadedRun:
    """A run as read from a file: its trajectory, and from a log its realtime timing."""

    trajectory: Trajectory
    source: Path
    timing: tuple[list[CommandTiming], float] | None = None
    """A realtime log's command timing: the samples and the control period (ms)."""


def _file_of(path: Path) -> Path:
    if not path.is_dir():
        return path
    for name in (RUN_LOG, _RUN_TRAJECTORY):
        if (path / name).is_file():
            return path / name
    raise LogError(f"{path}: a directory with neither {RUN_LOG} nor {_RUN_TRAJECTORY} (not a "
                   "run directory)")


def load_run(path: str | Path) -> LoadedRun:
    """The run in ``path`` (a log, a trajectory .npz, a run directory). Raises LogError (one
    line) for anything else, an unreadable file, a damaged log."""
    p = _file_of(Path(path))
    try:
        with p.open("rb") as f:
            head = f.read(8)
    except OSError as err:
        raise LogError(f"{p}: cannot read ({err.strerror})") from None
    if head.startswith(_ZIP_MAGIC):
        try:
            return LoadedRun(Trajectory.load(p), p)
        except NotATrajectory as err:
            raise LogError(str(err)) from None
        except OSError as err:
            raise LogError(f"{p}: cannot read ({err.strerror})") from None
    if not head.startswith(_MCAP_MAGIC):
        raise LogError(f"{p}: neither a log (MCAP) nor a trajectory (.npz)")
    return _from_log(read_log(p, keep=lambda t: trajectory_topic(t) or t == TIMING_TOPIC))


def _from_log(log: LogReadout) -> LoadedRun:
    from swarm.wire.codec import decode
    from swarm.wire.messages import MessageError

    from .readback import config_of, trajectory_of

    log.require_undamaged()
    traj = trajectory_of(log, config_of(log))
    timing = log.metadata.get(TIMING)
    try:
        samples = [decode(CommandTiming, m.data, m.topic) for m in log.messages
                   if m.topic == TIMING_TOPIC]
    except MessageError as err:
        raise LogError(f"{log.path}: {err}") from None
    period = float(timing["period_ms"]) if timing else None
    return LoadedRun(traj, log.path, (samples, period) if samples and period else None)


def write_figures(figures: Mapping[str, Figure], out_dir: str | Path, *, fmt: str = "png",
                  dpi: float = 200) -> list[Path]:
    """Save each figure as ``<out_dir>/<name>.<fmt>`` (the directory is made); their paths.
    Raises OSError if one cannot be written."""
    if fmt not in FORMATS:
        raise ValueError(f"format {fmt!r}: one of {', '.join(FORMATS)}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in figures.items():
        path = out / f"{name}.{fmt}"
        fig.savefig(path, dpi=dpi, metadata=_metadata(fmt))
        paths.append(path)
    return paths


def _metadata(fmt: str) -> dict[str, str | None]:
    """No creation date in PDF and SVG: the same run gives the same file."""
    if fmt == "pdf":
        return {"CreationDate": None}
    if fmt == "svg":
        return {"Date": None}
    return {}
