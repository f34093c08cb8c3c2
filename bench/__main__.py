"""``python -m bench [--quick] [--only SECTIONS] [--no-profile]``, from the repository root:
every section of :data:`bench.sections.SECTIONS`, in order (all by default), then the targets
and the report. Writes ``bench/results/runtime.json`` (``--out``), the py-spy profiles beside
it, the configs and run directories in ``work/`` beside it. Every run is bounded; every
process started is stopped by its pid.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
import traceback
from pathlib import Path
from typing import Any

import zenoh

from .harness import ROOT, Quiet, busy_load
from .report import print_report, write_json
from .results import Report
from .sections import SECTIONS, Context
from .targets import evaluate

RESULTS = Path(__file__).resolve().parent / "results"


def _git(*a: str) -> str:
    try:
        return subprocess.run(["git", *a], cwd=ROOT, capture_output=True, text=True,
                              timeout=10).stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        return "?"


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m bench", description="runtime benchmark: "
                                 "swarm up beside a bare-Zenoh baseline of the same pattern")
    ap.add_argument("--quick", action="store_true", help="shorter runs, fewer variants")
    ap.add_argument("--only", default=",".join(SECTIONS),
                    help=f"comma-separated sections out of {','.join(SECTIONS)}")
    ap.add_argument("--no-profile", action="store_true", help="leave the profile section out")
    ap.add_argument("--spacing", type=float, default=200.0, help="lockstep / realtime runs")
    ap.add_argument("--density-spacing", type=float, default=400.0)
    ap.add_argument("--sizes", default="3,12,50")
    ap.add_argument("--density-sizes", default="3,12,25,50")
    ap.add_argument("--rt-sizes", default="12,3", help="realtime runs")
    ap.add_argument("--sim-sizes", default="3,100,1000",
                    help="swarm sim runs (3: configs/two_leaders.toml; N: swarm gen N)")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--out", type=Path, default=RESULTS / "runtime.json")
    ap.add_argument("--quiet-wait", type=float, default=60.0,
                    help="before each run, wait up to this many s for other load to drop")
    ap.add_argument("--quiet-threshold", type=float, default=0.3, help="cores")
    ap.add_argument("--load", type=int, default=0, metavar="N",
                    help="run N CPU-bound processes throughout (a busy machine, reproducibly); "
                         "the quiet wait discounts them")
    return ap


def header(args: argparse.Namespace) -> tuple[dict[str, Any], dict[str, Any], dict[str, str]]:
    """The report's code, machine and commands: what was run, where, with what."""
    code = {"commit": _git("rev-parse", "--short", "HEAD"),
            "uncommitted_runtime_changes": _git("status", "--porcelain", "--", "swarm", "bus",
                                                "agents", "simworld", "leader", "launcher"
                                                ).splitlines(),
            "note": "the venv installs the repo editable: each run uses the working tree as it "
                    "is when its processes start"}
    machine = {"cpus": os.cpu_count(), "python": sys.version.split()[0],
               "zenoh": getattr(zenoh, "__version__", "?"), "quick": args.quick,
               "load_processes": args.load}
    return code, machine, {
        "this": " ".join([sys.executable, "-m", "bench", *sys.argv[1:]]),
        "runtime": "swarm up CFG --no-record --out DIR --run-id ID --no-progress",
        "baseline": f"{sys.executable} -m bench.bare world|agent PLAN --connect EP --run-id ID "
                    "[--id I] [--replay poses.json]"}


def main(argv: list[str] | None = None) -> int:
    """``python -m bench``: run the sections asked for, print the tables, write the JSON; the exit
    code."""
    ap = _parser()
    args = ap.parse_args(argv)
    only = {s.strip() for s in args.only.split(",") if s.strip()} - (
        {"profile"} if args.no_profile else set())
    if unknown := only - set(SECTIONS):
        ap.error(f"unknown sections: {', '.join(sorted(unknown))}")
    if args.load < 0:
        ap.error("--load must be >= 0")
    t0 = time.perf_counter()

    def progress(what: str) -> None:
        print(f"[{time.perf_counter() - t0:6.1f} s] {what}", flush=True)

    work = args.out.parent / "work"
    work.mkdir(parents=True, exist_ok=True)
    ctx = Context(work=work, results=args.out.parent, progress=progress,
                  quiet=Quiet(max_wait=args.quiet_wait,
                              threshold=args.quiet_threshold + args.load))
    report = Report(*header(args))
    report.machine["loadavg_start"] = os.getloadavg()
    with busy_load(args.load):
        for name in (s for s in SECTIONS if s in only):
            try:
                SECTIONS[name](args, ctx, report)
                if name in ("micro", "memory", "sim", "profile"):
                    progress(f"{name} done")
            except Exception as err:  # a failed section must not cost the others' figures
                report.errors[name] = "".join(traceback.format_exception(err))[-3000:]
                progress(f"{name} FAILED: {type(err).__name__}: {err}")
    report.elapsed_s = time.perf_counter() - t0
    report.foreign_cores_before_each_run = ctx.quiet.log
    report.machine["loadavg_end"] = os.getloadavg()
    write_json(report, args.out)  # kept should the report below fail
    report.targets = evaluate(report)
    report.code["commit_at_end"] = _git("rev-parse", "--short", "HEAD")
    write_json(report, args.out)
    print_report(report)
    for name, text in report.errors.items():
        print(f"\nsection {name} FAILED:\n{text}", file=sys.stderr)
    print(f"JSON: {args.out}  ({report.elapsed_s:.0f} s)")
    return 1 if report.errors else 0


if __name__ == "__main__":
    sys.exit(main())
