"""``swarm sweep`` speed: points per minute on 1 process and on every core.

The whole command in a fresh process, into a new directory each time: the paper's §6.2 config
at its full 120 s, ``formation.k_a`` x ``tracking.k1`` (4 x 4 values) x S seeds (64 points
at the default 4; two sizes give the cost of one more point, the start-up aside).
Three figures per run: the sweep's own rate as it prints it (first submission to last row:
the workers' start, numba's cache load in each, and every point); the command's wall time
(Python start, imports, the points' validation, the runs, the table, the plots); and the CPU
time of the command and its workers (on a shared machine the least load-dependent of the
three; the pool waits for its workers, so theirs are counted). Writes
``bench/results/sweep_speed.json``.

    python bench/sweep_speed.py [--jobs 1,2] [--seeds 4,16] [--duration 120]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GRID = ["--set", "formation.k_a=0.5,0.75,1,1.5", "--set", "tracking.k1=0.5,1,1.5,2"]


def _cpu() -> float:
    """CPU seconds (user + system) of the finished children."""
    use = resource.getrusage(resource.RUSAGE_CHILDREN)
    return use.ru_utime + use.ru_stime


def measure(jobs: int, duration: float, seeds: int) -> dict[str, float]:
    """One sweep on ``jobs`` processes: points, the sweep's seconds, the command's."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "launcher.cli", "sweep",
               str(ROOT / "configs" / "two_leaders.toml"), *GRID, "--seeds", str(seeds), "--set",
               f"run.duration={duration:g}", "--jobs", str(jobs), "--no-progress", "-o",
               str(Path(tmp) / "s")]
        cpu0, t0 = _cpu(), time.perf_counter()
        done = subprocess.run(cmd, capture_output=True, text=True, check=False, cwd=ROOT)
        wall, cpu = time.perf_counter() - t0, _cpu() - cpu0
    m = re.search(r"^(\d+) points: (\d+) run now on .* in ([\d.]+) s", done.stdout, re.M)
    if done.returncode != 0 or m is None:
        raise RuntimeError(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stderr}")
    points, sweep_s = int(m.group(2)), float(m.group(3))
    return {"jobs": jobs, "points": points, "sweep_s": sweep_s, "command_s": wall,
            "cpu_s": cpu, "points_per_min_sweep": 60 * points / sweep_s,
            "points_per_min_command": 60 * points / wall,
            "points_per_cpu_min": 60 * points / cpu}


def main(argv: list[str] | None = None) -> int:
    """``python bench/sweep_speed.py``: a sweep's points per second by worker count."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", default=f"1,{len(os.sched_getaffinity(0))}",
                    help="worker counts to measure, comma-separated")
    ap.add_argument("--duration", type=float, default=120.0, help="simulated seconds a point")
    ap.add_argument("--seeds", default="4",
                    help="seeds per point, comma-separated: one sweep of 16 x S points each")
    ap.add_argument("-o", "--output", type=Path,
                    default=ROOT / "bench" / "results" / "sweep_speed.json")
    args = ap.parse_args(argv)
    load0 = os.getloadavg()
    rows = [measure(int(j), args.duration, int(s))
            for s in args.seeds.split(",") for j in args.jobs.split(",")]
    for r in rows:
        print(f"{r['jobs']} processes: {r['points']:.0f} points, sweep {r['sweep_s']:.1f} s "
              f"({r['points_per_min_sweep']:,.0f} points/min), command {r['command_s']:.1f} s "
              f"({r['points_per_min_command']:,.0f} points/min), {r['cpu_s']:.1f} CPU s "
              f"({r['points_per_cpu_min']:,.0f} points per CPU-minute)")
    report = {"what": "swarm sweep points/min (issue 21)", "duration_s": args.duration,
              "cores": len(os.sched_getaffinity(0)), "loadavg_start": load0,
              "loadavg_end": os.getloadavg(), "rows": rows}
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    print(f"load average {load0[0]:.1f} -> {os.getloadavg()[0]:.1f}; wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
