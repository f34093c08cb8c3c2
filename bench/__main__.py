"""``python -m bench [--quick] [--only SECTIONS] [--no-profile]``, from the repository root.

Sections (all by default): **main** (``swarm up configs/two_leaders.toml`` as a user runs it,
with its recorder and with ``--no-record``, spawn to exit), **micro** (per-call costs),
**lockstep** (ticks/s at N = 3, 12, 50 with CPU per tick per role, beside the baseline, and
the variants), **realtime** (N = 12 and 3 at 50 Hz: state -> cmd latency beside the
baseline's, idle or with ``--load N``), **density** (N = 3 .. 50 at 400 cm: pose messages
received per agent per tick against the neighbourhood), **memory** (every process by role,
mid-run; a fresh interpreter per import set), **sim** (``swarm sim`` robot-steps/s) and
**profile** (py-spy, when installed, and the tick anatomy).

Writes ``bench/results/runtime.json`` (``--out``), the py-spy profiles beside it, the configs
and run directories in ``work/`` beside it. Every run is bounded; every process started is
stopped by its pid.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import zenoh

from swarm.config.model import load_config

from .harness import ROOT, Quiet, busy_load
from .micro import import_memory, micro
from .report import print_report, write_json
from .results import LockstepRow, RealtimeResult, Report
from .sections import VARIANTS, Context, lockstep_pair, main_job, profile_section, realtime_pair
from .sim_speed import measure
from .targets import evaluate

SECTIONS = ("main", "micro", "lockstep", "realtime", "density", "memory", "sim", "profile")
RESULTS = Path(__file__).resolve().parent / "results"


def _git(*a: str) -> str:
    try:
        return subprocess.run(["git", *a], cwd=ROOT, capture_output=True, text=True,
                              timeout=10).stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        return "?"


def _sizes(text: str) -> list[int]:
    return [int(x) for x in text.split(",") if x.strip()]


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


def _sections(a: argparse.Namespace, ctx: Context, r: Report,
              progress: Callable[[str], None]) -> dict[str, Callable[[], None]]:
    # simulated seconds per run: enough ticks for a steady rate, bounded wall time on 2 cores
    dur = {3: 3.0, 12: 2.0, 25: 1.0, 50: 1.0} if a.quick else {3: 10.0, 12: 5.0, 25: 3.0,
                                                                50: 2.0}
    reps = {} if a.quick else {3: 3, 12: 2}

    def memory_of(run: str, pair: LockstepRow | RealtimeResult) -> None:
        r.memory[run], r.memory[f"{run} baseline"] = pair.memory_runtime, pair.memory_baseline

    def main() -> None:
        config = ROOT / "configs" / "two_leaders.toml"
        r.main = m = main_job(ctx, config, load_config(config).steps, 1 if a.quick else 2)
        progress(f"main job: {m.ticks_per_s or 0:.0f} ticks/s with its recorder, "
                 f"recorder {100 * (m.recorder_overhead or 0):.0f} % of the wall time")

    def micro_() -> None:
        ctx.quiet.wait()
        r.micro = micro(ctx.work)

    def lockstep() -> None:
        for n in _sizes(a.sizes):
            variants = tuple(VARIANTS) if not a.quick or n <= 3 else (next(iter(VARIANTS)),)
            row = lockstep_pair(ctx, n, a.spacing, dur.get(n, 1.0), a.seed + n, "ls",
                                repeats=reps.get(n, 1), variants=variants)
            r.lockstep.append(row)
            memory_of(f"lockstep N={n}", row)
            progress(f"lockstep N={n}: runtime {row.runtime.ticks_per_s or 0:.1f} t/s, "
                     f"baseline {row.baseline.ticks_per_s or 0:.1f} t/s")

    def realtime() -> None:
        for n in _sizes(a.rt_sizes):
            rt = realtime_pair(ctx, n, a.spacing, 4.0 if a.quick else 10.0, a.seed + n)
            r.realtime.append(rt)
            memory_of(f"realtime N={n}", rt)
            progress(f"realtime N={n}: p99 {rt.runtime.router.p99_ms or 0:.2f} ms, "
                     f"baseline {rt.baseline.router.p99_ms or 0:.2f} ms")

    def density() -> None:
        for n in _sizes(a.density_sizes):
            row = lockstep_pair(ctx, n, a.density_spacing, dur.get(n, 1.0), a.seed + 100 + n,
                                "dens", mem=False)
            r.density.append(row)
            nb = row.neighbourhood
            rx = row.received_runtime.received_per_tick_mean
            progress(f"density N={n}: rx/tick {rx or 0:.2f}, nbrs "
                     f"{nb.neighbours_mean if nb else 0:.2f}")

    def memory() -> None:
        r.import_memory = import_memory()
        if not r.memory:  # no run sampled it: one N = 12 lockstep pair does
            memory_of("lockstep N=12", lockstep_pair(ctx, 12, a.spacing, dur[12], a.seed + 12,
                                                     "mem"))

    def sim() -> None:
        ctx.quiet.wait()  # in-process: the best of 2 or 3, so numba's first load is not timed
        r.sim = measure([3, 100, 1000], repeat=2 if a.quick else 3)

    def profile() -> None:
        r.profile = profile_section(ctx, 4 if a.quick else 8, a.seed)

    return {"main": main, "micro": micro_, "lockstep": lockstep, "realtime": realtime,
            "density": density, "memory": memory, "sim": sim, "profile": profile}


def main(argv: list[str] | None = None) -> int:
    ap = _parser()
    args = ap.parse_args(argv)
    only = {s.strip() for s in args.only.split(",") if s.strip()} - (
        {"profile"} if args.no_profile else set())
    if unknown := only - set(SECTIONS):
        ap.error(f"unknown sections: {', '.join(sorted(unknown))}")
    if args.load < 0:
        ap.error("--load must be >= 0")
    work = args.out.parent / "work"
    work.mkdir(parents=True, exist_ok=True)
    ctx = Context(work=work, results=args.out.parent,
                  quiet=Quiet(max_wait=args.quiet_wait,
                              threshold=args.quiet_threshold + args.load))
    report = Report(*header(args))
    t0 = time.perf_counter()

    def progress(what: str) -> None:
        print(f"[{time.perf_counter() - t0:6.1f} s] {what}", flush=True)

    sections = _sections(args, ctx, report, progress)
    with busy_load(args.load):
        for name in (s for s in SECTIONS if s in only):
            try:
                sections[name]()
                if name in ("micro", "memory", "sim", "profile"):
                    progress(f"{name} done")
            except Exception as err:  # a failed section must not cost the others' figures
                report.errors[name] = "".join(traceback.format_exception(err))[-3000:]
                progress(f"{name} FAILED: {type(err).__name__}: {err}")
    report.elapsed_s = time.perf_counter() - t0
    report.foreign_cores_before_each_run = ctx.quiet.log
    write_json(report, args.out)  # kept should the report below fail
    report.targets = evaluate(report)
    report.code["commit_at_end"] = _git("rev-parse", "--short", "HEAD")
    write_json(report, args.out)
    print_report(report)
    c = report.code
    print(f"\ncode: {c['commit']}..{c['commit_at_end']}" + (
        f" + uncommitted {c['uncommitted_runtime_changes']}"
        if c["uncommitted_runtime_changes"] else ""))
    for name, text in report.errors.items():
        print(f"\nsection {name} FAILED:\n{text}", file=sys.stderr)
    print(f"JSON: {args.out}  ({report.elapsed_s:.0f} s)")
    return 1 if report.errors else 0


if __name__ == "__main__":
    sys.exit(main())
