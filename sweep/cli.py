"""The ``swarm sweep`` command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tqdm import tqdm

from swarm.config.argtypes import number_above
from swarm.config.overrides import OverrideError

from .grid import Field, parse_set

__all__ = ["register_sweep_command"]

EXIT_BAD_INPUT = 2


def _field(text: str) -> Field:
    """An argparse type: ``PATH=V1,V2,...``."""
    try:
        return parse_set(text)
    except OverrideError as err:  # a SweepError, or a malformed path or value
        raise argparse.ArgumentTypeError(str(err)) from None


def cmd_sweep(args: argparse.Namespace) -> int:
    from .engine import default_jobs
    from .runner import Sweep, run_sweep

    if not (args.set or args.points or args.seeds):
        print("error: nothing to sweep: give --set, --points or --seeds", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.cluster is not None and args.jobs is not None:
        print("error: --jobs: not with --cluster (the cluster's workers run the points)",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    jobs = args.jobs or default_jobs()
    sweep = Sweep(Path(args.config), args.set, args.points, args.seeds, args.output)
    progress = sys.stderr.isatty() if args.progress is None else args.progress
    try:
        done = run_sweep(sweep, jobs=jobs, cluster=args.cluster, progress=progress,
                         say=lambda line: tqdm.write(line, file=sys.stderr))
    except OverrideError as err:  # a SweepError, or a malformed path or value
        for line in str(err).splitlines():
            print(f"error: {line}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as err:
        print(f"error: -o {args.output}: cannot write ({err.strerror or err})", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        # On a line of its own: the bar's last drawing may still be on the current one.
        print(("\n" if progress else "") + _kept(args.output / "sweep.csv"), file=sys.stderr)
        return 130
    where = (f"on the cluster {args.cluster}" if args.cluster
             else f"on {jobs} process{'es' if jobs > 1 else ''}")
    rate = f", {60 * done.ran / done.wall:,.0f} points/min" if done.ran and done.wall else ""
    print(f"{done.points} points: {done.ran} run now {where} in {done.wall:.1f} s{rate}, "
          f"{done.points - done.ran} done before")
    print(f"table: {done.table}")
    for f in done.plots:
        print(f"plot: {f}")
    return 0


def _kept(table: Path) -> str:
    """What an interrupted sweep kept, as its table says."""
    try:
        with table.open("rb") as f:
            rows = max(0, sum(line.endswith(b"\n") for line in f) - 1)
    except OSError:
        return "interrupted before any point ran: nothing was written"
    return (f"interrupted: {rows:,} finished point{'s' if rows != 1 else ''} kept in {table}; "
            "the same command resumes the sweep")


def register_sweep_command(add: Callable[..., Any]) -> None:
    sp = add("sweep", cmd_sweep,
             "run the fast sim over a grid or list of config values and seeds, on every core "
             "or a Dask cluster; a table of every summary figure and a plot per field")
    sp.add_argument("config", help="the TOML config every point starts from (swarm check "
                                    "validates it)")
    sp.add_argument("--set", action="append", type=_field, default=[], metavar="PATH=V1,V2,...",
                    help="a config field by its dotted path (formation.k_a, robots[0].start) "
                         "and its values, TOML (0.5,1 or [0,125,0],[10,125,0]); repeat it: the "
                         "points are every combination")
    sp.add_argument("--points", type=Path, metavar="FILE.csv",
                    help="a list of points: a CSV whose header is dotted paths, one point per "
                         "row (times the --set grid, if any)")
    sp.add_argument("--seeds", type=number_above(1, int, inclusive=True), metavar="S",
                    help="run every point with run.seed = 0, 1, ..., S-1 (default: the "
                         "config's own seed)")
    sp.add_argument("-o", "--output", type=Path, required=True, metavar="DIR",
                    help="the sweep's directory: new or empty, or one this same sweep wrote "
                         "(it resumes); gets sweep.csv, sweep.json and plots/")
    sp.add_argument("--jobs", type=number_above(1, int, inclusive=True), metavar="N",
                    help="worker processes (default: this machine's cores)")
    sp.add_argument("--cluster", metavar="ADDRESS",
                    help="run on the Dask cluster whose scheduler is at ADDRESS "
                         "(tcp://host:8786) instead of local processes; needs distributed")
    sp.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                    help="show a progress bar (default: when stderr is a terminal)")
