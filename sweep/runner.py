"""``swarm sweep``'s work: the points, their runs on the executor, the table, the plots.

Everything that can be wrong with the input (a path, a value, a point the config refuses, an
output directory holding another sweep) is found before anything is written or run. Then
each point not already in the table is submitted; rows are kept as they finish
(:class:`sweep.store.SweepStore`); when all are done the table is put in the sweep's order
and plotted. An interrupted sweep keeps its finished rows, and the same command resumes it.
"""

from __future__ import annotations

import concurrent.futures as cf
import time
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from swarm.config.model import ConfigError, load_config

from .engine import executor
from .figures import FIGURES, run_point
from .grid import Field, Point, SweepError, cell_text, points_of, read_points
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
    """The config's bytes and TOML document; the config itself must be valid."""
    try:
        load_config(path)
    except ConfigError as err:
        raise SweepError("\n".join(err.problems)) from None
    data = path.read_bytes()
    return data, tomllib.loads(data.decode("utf-8-sig"))


def _seed_of(point: Point, doc: dict[str, Any]) -> str:
    return str(point.seed if point.seed is not None else doc.get("run", {}).get("seed", 0))


def run_sweep(sweep: Sweep, *, jobs: int, cluster: str | None = None,
              progress: bool = False) -> SweepOutcome:
    """Run (or resume) ``sweep``; raises SweepError for bad input, before writing anything."""
    config_bytes, base = _base(sweep.config)
    listed = read_points(sweep.points) if sweep.points is not None else None
    paths, points, docs = points_of(base, listed, sweep.grid, sweep.seeds)
    keys = [(*(cell_text(v) for v in p.values), _seed_of(p, d))
            for p, d in zip(points, docs, strict=True)]
    header = [*paths, "seed", *FIGURES]
    store = SweepStore(sweep.out, config_bytes, header, keys)
    store.check()
    # The executor first: a cluster that cannot be reached is refused before the directory
    # is made. A local pool starts its processes only when points are submitted.
    with executor(jobs, cluster) as ex, store:
        todo = store.todo()
        t0 = time.perf_counter()
        _run(ex, todo, store, docs, keys, lambda i: points[i].label(paths), progress)
        wall = time.perf_counter() - t0
        store.finish()
    rows = [dict(zip(header, store.rows[k], strict=True)) for k in keys]
    unit = str(base.get("run", {}).get("length_unit", "cm"))
    plots = plot_sweep(sweep.config.stem, paths, points, rows, sweep.out / "plots", unit)
    return SweepOutcome(len(keys), len(todo), wall, store.table, plots)


def _run(ex: cf.Executor, todo: Sequence[int], store: SweepStore,
         docs: Sequence[dict[str, Any]], keys: Sequence[tuple[str, ...]],
         label: Callable[[int], str], progress: bool) -> None:
    """Submit the points ``todo``, keep each row as it finishes; on any exit but the last
    row, cancel what has not started (a Ctrl-C leaves the rows done so far, and only those)."""
    futures = {ex.submit(run_point, docs[i]): i for i in todo}
    try:
        with tqdm(total=len(keys), initial=len(keys) - len(todo), unit="point",
                  desc="sweep", disable=not progress, leave=False) as bar:
            for fut in cf.as_completed(futures):
                i = futures[fut]
                try:
                    cells = fut.result()
                except cf.process.BrokenProcessPool as err:
                    raise SweepError(f"{label(i)}: a worker process died ({err}); rerun the "
                                     "same command to resume") from None
                store.add([*keys[i], *cells])
                bar.update()
    except BaseException:
        for fut in futures:
            fut.cancel()
        raise
