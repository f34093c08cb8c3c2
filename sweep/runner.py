"""``swarm sweep``'s work: the points, their runs on the executor, the table, the plots.

Everything that can be wrong with the input (a path, a value, a point the config refuses, an
output directory holding another sweep) is found before anything is written or run. Then
each point not already in the table is submitted; rows are kept as they finish
(:class:`sweep.store.SweepStore`); when all are done the table is put in the sweep's order
and plotted. An interrupted sweep keeps its finished rows, and the same command resumes it.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import signal
import time
import tomllib
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from swarm.config.model import ConfigError, load_config

from .engine import executor
from .figures import FIGURES, run_point
from .grid import Field, Points, SweepError, axes, check, points_of, read_points
from .plot import plot_sweep
from .store import SweepStore

__all__ = ["Sweep", "SweepOutcome", "run_sweep"]


@dataclass(frozen=True)
class Sweep:
    """What ``swarm sweep`` was asked for."""

    config: Path
    grid: Sequence[Field]
    points: Path | None
    seeds: int | None
    out: Path


@dataclass(frozen=True)
class SweepOutcome:
    points: int
    ran: int
    """Points run by this call (the others were in the table already)."""
    wall: float
    """Seconds from the first submission to the last row."""
    table: Path
    plots: list[Path]


def _base(path: Path) -> tuple[bytes, dict[str, Any]]:
    """The config's bytes and TOML document; the config itself must be valid. A
    ``[controller]`` file is named by its absolute path in the document, so every point
    (parsed wherever it runs) finds the one beside the config."""
    try:
        cfg = load_config(path)
    except ConfigError as err:
        raise SweepError("\n".join(err.problems)) from None
    data = path.read_bytes()
    doc = tomllib.loads(data.decode("utf-8-sig"))
    if cfg.controller is not None and cfg.controller.is_file:
        doc["controller"]["function"] = f"{cfg.controller.source.path}:{cfg.controller.name}"
    return data, doc


BIG = 100_000
"""A sweep of more points says how many, and how long they will take, before it starts."""


def run_sweep(sweep: Sweep, *, jobs: int, cluster: str | None = None,
              progress: bool = False, say: Callable[[str], None] = print) -> SweepOutcome:
    """Run (or resume) ``sweep``; raises SweepError for bad input, before writing anything
    (but for a combination of values only its own point shows: then when it runs, the rows
    finished so far kept). ``say`` prints a line for the user."""
    config_bytes, base = _base(sweep.config)
    listed = read_points(sweep.points) if sweep.points is not None else None
    points = points_of(base, listed, sweep.grid, sweep.seeds, checked=False)
    if len(points) > BIG:
        say(f"{len(points):,} points on "
            f"{f'the cluster {cluster}' if cluster else f'{jobs} processes'}; the expected "
            "time follows the first point; Ctrl-C stops it, the same command resumes")
    along = axes(points)
    check(points, tqdm(along, unit="point", desc="checking", disable=not progress,
                       leave=False))
    header = [*points.paths, "seed", *FIGURES]
    store = SweepStore(sweep.out, config_bytes, header, points.keys, points.digest())
    store.check()
    # The executor first: a cluster that cannot be reached is refused before the directory
    # is made. A local pool starts its processes only when points are submitted.
    with executor(jobs, cluster) as ex, store:
        t0 = time.perf_counter()
        ran = _run(ex, points, store, progress, 2 * jobs,
                   say if len(points) > BIG else None)
        wall = time.perf_counter() - t0
        store.finish()
    rows = [dict(zip(header, store.rows[k], strict=True)) for k in points.keys]
    unit = str(base.get("run", {}).get("length_unit", "cm"))
    plots = plot_sweep(sweep.config.stem, points.paths, points, rows, sweep.out / "plots", unit)
    return SweepOutcome(len(points), ran, wall, store.table, plots)


@contextlib.contextmanager
def _no_interrupt() -> Iterator[None]:
    """A Ctrl-C during the block is held back and raised at its end: a pool starts a worker
    inside ``submit``, and a KeyboardInterrupt there would cut the worker's start-up data
    short (the worker then dies with a traceback of its own). Main thread only."""
    held: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: held.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if held:
            raise KeyboardInterrupt


def _run(ex: cf.Executor, points: Points, store: SweepStore, progress: bool, window: int,
         pace: Callable[[str], None] | None) -> int:
    """Run the points not in the table yet, at most ``window`` submitted at a time (each
    made just before it is submitted), keeping each row as it finishes; the number run. On
    any exit but the last row, what has not started is cancelled (a Ctrl-C leaves the rows
    done so far, and only those). ``pace``: told the expected time once the pool has finished
    a point on every worker after its first."""
    running: dict[cf.Future[list[str]], int] = {}
    ran = 0
    first = 0.0

    def collect() -> None:
        nonlocal ran, pace, first
        done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
        for fut in done:
            i = running.pop(fut)
            point = points[i]
            try:
                cells = fut.result()
            except cf.process.BrokenProcessPool as err:
                raise SweepError(f"{point.label(points.paths)}: a worker process died ({err}); "
                                 "rerun the same command to resume") from None
            except ConfigError as err:
                raise SweepError("\n".join(
                    f"{point.label(points.paths)}: {line}" for line in err.problems)
                    + f"\n(the {len(store.rows):,} rows finished are kept in {store.table})"
                    ) from None
            store.add([*points.key(point), *cells])
            ran += 1
            bar.update()
            if ran == 1:
                first = time.perf_counter()  # the pool is up and compiled: the pace from here
            elif pace is not None and ran > window // 2:
                # the wall time a point takes at the pool's throughput, every worker busy
                each = (time.perf_counter() - first) / (ran - 1)
                left = (len(points) - bar.n) * each
                pace(f"expected time: about {left / 3600:,.1f} h ({each:.3g} s per point so "
                     "far, on every worker)")
                pace = None

    with tqdm(total=len(points), initial=len(store.rows), unit="point", desc="sweep",
              disable=not progress, leave=False) as bar:
        try:
            for i in store.todo():
                while len(running) >= window:
                    collect()
                with _no_interrupt():
                    running[ex.submit(run_point, points.doc(points[i]))] = i
            while running:
                collect()
        except BaseException:
            for fut in running:
                fut.cancel()
            raise
    return ran
