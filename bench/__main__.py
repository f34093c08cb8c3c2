"""``python -m bench [--quick] [--only SECTIONS] [--no-profile]``, from the repository root.

Sections (``--only main,micro,lockstep,realtime,density,memory,sim,profile``, all by
default):

- **main** — the main job as a user runs it, ``swarm up configs/two_leaders.toml`` (the
  paper's 120 s, 12,000 ticks), start-up and summary included, with its recorder and with
  ``--no-record``: ticks/s and what the recorder costs;
- **micro** — per-call costs in one process (:mod:`bench.micro`);
- **lockstep** — ticks/s for N = 3, 12, 50 robot processes (``swarm gen`` configs, spacing
  200 cm as in ``configs/swarm50.toml``), each beside the bare-Zenoh baseline, with CPU per
  tick per role, and the variants (:mod:`bench.sections`);
- **realtime** — N = 12 and the paper's N = 3 (``--rt-sizes``), 50 Hz control:
  state(i, k) -> cmd(i, k) latency, p99 and worst against the baseline's of the same run
  (idle, or on a machine made busy with ``--load N``);
- **density** — N = 3, 12, 25, 50 at a constant, sparser spacing (400 cm): pose messages
  received per agent per tick against the neighbourhood;
- **memory** — RSS / USS / PSS of every role process by role, sampled mid-run in the
  lockstep and realtime runs (one N = 12 lockstep pair when neither is selected), beside the
  bare processes; and a fresh interpreter's RSS after each import set;
- **sim** — ``swarm sim`` robot-steps/s at N = 3, 100, 1000, vectorized and exact, in-process
  and as the whole command (:mod:`bench.sim_speed`);
- **profile** — py-spy on an N = 3 run and on its baseline (skipped, with a note, when
  py-spy is not installed), and the tick anatomy.

Writes ``bench/results/runtime.json`` (``--out``), and the py-spy raw profiles beside it; the
generated configs and run directories go to ``work/`` beside it. The machine may have 2
cores: every run is bounded (a few seconds of sim time; the profiled run is stopped after
its recording) and every process started here is stopped by its pid.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from swarm.config.model import load_config

from .harness import ROOT, Quiet, busy_load
from .micro import import_memory, micro
from .report import print_report, print_targets, write_json
from .results import Report
from .sections import (
    VARIANTS,
    Context,
    lockstep_pair,
    main_job,
    profile_section,
    realtime_pair,
)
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
    ap = argparse.ArgumentParser(prog="python -m bench",
                                 description="runtime benchmark: swarm up beside a bare-Zenoh "
                                             "baseline of the same pattern")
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


@dataclass
class _Sections:
    """The sections, run in order; one that fails is reported and the others go on."""

    args: argparse.Namespace
    ctx: Context
    report: Report
    dur: dict[int, float]
    """Simulated seconds of a lockstep run by N: enough ticks for a steady rate."""
    rt_dur: float
    prof_s: float
    reps: dict[int, int]
    t0: float = field(default_factory=time.perf_counter)

    def progress(self, what: str) -> None:
        print(f"[{time.perf_counter() - self.t0:6.1f} s] {what}", flush=True)

    def attempt(self, name: str, section: Callable[[], None]) -> None:
        try:
            section()
        except Exception as err:  # a failed run must not cost the others' figures
            self.report.errors[name] = "".join(traceback.format_exception(err))[-3000:]
            self.progress(f"{name} FAILED: {type(err).__name__}: {err}")

    def main(self) -> None:
        config = ROOT / "configs" / "two_leaders.toml"
        steps = load_config(config).steps
        m = main_job(self.ctx, config, steps, repeats=1 if self.args.quick else 2)
        self.report.main = m
        self.progress(f"main job: {m.ticks_per_s or 0:.0f} ticks/s with its recorder, "
                      f"recorder {100 * (m.recorder_overhead or 0):.0f} % of the wall time")

    def micro(self) -> None:
        self.ctx.quiet.wait()
        self.report.micro = micro(self.ctx.work)
        self.progress("micro done")

    def lockstep(self) -> None:
        a, r = self.args, self.report
        for n in _sizes(a.sizes):
            variants = tuple(VARIANTS) if not a.quick or n <= 3 else (
                "router of its own (swarm up before)",)
            row = lockstep_pair(self.ctx, n, a.spacing, self.dur.get(n, 1.0), a.seed + n, "ls",
                                repeats=self.reps.get(n, 1), variants=variants)
            r.lockstep.append(row)
            r.memory[f"lockstep N={n}"] = row.memory_runtime
            r.memory[f"lockstep N={n} baseline"] = row.memory_baseline
            self.progress(f"lockstep N={n}: runtime {row.runtime.ticks_per_s or 0:.1f} t/s, "
                          f"baseline {row.baseline.ticks_per_s or 0:.1f} t/s")

    def realtime(self) -> None:
        a, r = self.args, self.report
        for n in _sizes(a.rt_sizes):
            rt = realtime_pair(self.ctx, n, a.spacing, self.rt_dur, a.seed + n)
            r.realtime.append(rt)
            r.memory[f"realtime N={n}"] = rt.memory_runtime
            r.memory[f"realtime N={n} baseline"] = rt.memory_baseline
            self.progress(f"realtime N={n}: p99 {rt.runtime.router.p99_ms or 0:.2f} ms, "
                          f"baseline {rt.baseline.router.p99_ms or 0:.2f} ms")

    def density(self) -> None:
        a = self.args
        for n in _sizes(a.density_sizes):
            row = lockstep_pair(self.ctx, n, a.density_spacing, self.dur.get(n, 1.0),
                                a.seed + 100 + n, "dens", mem=False)
            self.report.density.append(row)
            nb = row.neighbourhood
            self.progress(f"density N={n}: rx/tick "
                          f"{row.received_runtime.received_per_tick_mean or 0:.2f}, nbrs "
                          f"{nb.neighbours_mean if nb else 0:.2f}")

    def memory(self) -> None:
        a, r = self.args, self.report
        r.import_memory = import_memory()
        if not r.memory:  # no run sampled it: one N = 12 lockstep pair does
            row = lockstep_pair(self.ctx, 12, a.spacing, self.dur[12], a.seed + 12, "mem")
            r.memory["lockstep N=12"] = row.memory_runtime
            r.memory["lockstep N=12 baseline"] = row.memory_baseline
        self.progress("memory done")

    def sim(self) -> None:
        self.ctx.quiet.wait()
        # in-process: the best of 2 or 3, so numba's first load is not the simulation's time
        self.report.sim = measure([3, 100, 1000], repeat=2 if self.args.quick else 3)
        self.progress("sim done")

    def profile(self) -> None:
        self.report.profile = profile_section(self.ctx, self.prof_s, self.args.seed)
        self.progress("profile done")


def main(argv: list[str] | None = None) -> int:
    ap = _parser()
    args = ap.parse_args(argv)
    only = {s.strip() for s in args.only.split(",") if s.strip()}
    if unknown := only - set(SECTIONS):
        ap.error(f"unknown sections: {', '.join(sorted(unknown))}")
    if args.no_profile:
        only.discard("profile")
    work = args.out.parent / "work"
    work.mkdir(parents=True, exist_ok=True)
    if args.load < 0:
        ap.error("--load must be >= 0")
    ctx = Context(work=work, results=args.out.parent,
                  quiet=Quiet(max_wait=args.quiet_wait,
                              threshold=args.quiet_threshold + args.load))
    # sim seconds per run: enough ticks for a steady rate, bounded wall time on 2 cores
    if args.quick:
        dur = {3: 3.0, 12: 2.0, 25: 1.0, 50: 1.0}
        rt_dur, prof_s, reps = 4.0, 4, {}
    else:
        dur = {3: 10.0, 12: 5.0, 25: 3.0, 50: 2.0}
        rt_dur, prof_s, reps = 10.0, 8, {3: 3, 12: 2}

    report = Report(
        code={"commit": _git("rev-parse", "--short", "HEAD"),
              "uncommitted_runtime_changes": _git(
                  "status", "--porcelain", "--", "swarm", "bus", "agents", "simworld",
                  "leader", "launcher").splitlines(),
              "note": "the venv installs the repo editable: each run uses the working tree "
                      "as it is when its processes start"},
        machine={"cpus": os.cpu_count(), "python": sys.version.split()[0],
                 "zenoh": getattr(zenoh, "__version__", "?"), "quick": args.quick,
                 "load_processes": args.load},
        commands={"this": " ".join([sys.executable, "-m", "bench", *sys.argv[1:]]),
                  "runtime": "swarm up CFG --no-record --out DIR --run-id ID --no-progress",
                  "baseline": f"{sys.executable} -m bench.bare world|agent PLAN --connect EP "
                              "--run-id ID [--id I] [--replay poses.json]"})
    run = _Sections(args, ctx, report, dur, rt_dur, prof_s, reps)
    sections: dict[str, Callable[[], None]] = {
        "main": run.main, "micro": run.micro, "lockstep": run.lockstep, "realtime": run.realtime,
        "density": run.density, "memory": run.memory, "sim": run.sim, "profile": run.profile}
    with busy_load(args.load):
        for name in SECTIONS:
            if name in only:
                run.attempt(name, sections[name])
    report.elapsed_s = time.perf_counter() - run.t0
    report.foreign_cores_before_each_run = ctx.quiet.log
    write_json(report, args.out)  # kept should the report below fail
    report.targets = evaluate(report)
    report.code["commit_at_end"] = _git("rev-parse", "--short", "HEAD")
    write_json(report, args.out)
    print_report(report)
    print_targets(report)
    c = report.code
    print(f"\ncode: {c['commit']}..{c['commit_at_end']}"
          + (f" + uncommitted {c['uncommitted_runtime_changes']}"
             if c["uncommitted_runtime_changes"] else ""))
    for name, err in report.errors.items():
        print(f"\nsection {name} FAILED:\n{err}", file=sys.stderr)
    print(f"JSON: {args.out}  ({report.elapsed_s:.0f} s)")
    return 1 if report.errors else 0


if __name__ == "__main__":
    sys.exit(main())
