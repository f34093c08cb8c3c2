"""``swarm sim`` speed: robot-steps/s of the compiled fast path against the exact one.

For N = 3 (configs/two_leaders.toml, 120 s), N = 100 and N = 1000 (``swarm gen N --seed 1
--duration 20``), each path is timed twice in the same run:

* **command**: the whole ``swarm sim CONFIG -o OUT --no-progress [--exact]`` in a fresh
  process, start-up included (Python, imports, config, numba's start where it is used, the
  sim, the trajectory file, the summary); beside it the sim's own share as the command
  prints it ("ticks in X s wall", numba's start included);
* **in-process**: ``simulate`` alone, warm (best of ``--repeat``), and the command's other
  phases in-process (load, save, summarize), to say where its time goes.

``python -m bench --only sim`` runs it as one of its sections, with the targets. The exact
path at N = 1000 runs 1 s only (``--exact-duration``). The numba cache is warmed first.
Alone, it prints a table and writes ``bench/results/sim_speed.json``::

    python -m bench.sim_speed [--sizes 3,100,1000] [--repeat 3] [--skip-summarize-over N]
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from .harness import ROOT, SWARM
from .results import SimRow

__all__ = ["TARGET", "measure", "table_of"]

RESULTS = ROOT / "bench" / "results" / "sim_speed.json"
TARGET = 1e6  # robot-steps/s, issue 11, N = 100 and N = 1000, start-up included
_SIM_LINE = re.compile(r"^(\d+) ticks in ([\d.]+) s wall", re.M)


def _run(cmd: list[str], cwd: Path) -> tuple[float, str]:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr}")
    return time.perf_counter() - t0, proc.stdout


def _with_duration(src: Path, dst: Path, duration: float) -> Path:
    dst.write_text(re.sub(r"(?m)^duration = [\d.]+", f"duration = {duration:g}",
                          src.read_text(encoding="utf-8"), count=1), encoding="utf-8")
    return dst


def _cases(sizes: list[int], tmp: Path, exact_duration: float) -> list[tuple[int, str, Path]]:
    """(N, path, config) for every case."""
    out: list[tuple[int, str, Path]] = []
    for n in sizes:
        cfg = ROOT / "configs" / "two_leaders.toml"
        if n != 3:
            cfg = tmp / f"g{n}.toml"
            _run([SWARM, "gen", str(n), "--seed", "1", "--duration", "20", "-o", str(cfg)], tmp)
        short = cfg if n <= 100 else _with_duration(cfg, tmp / f"g{n}_short.toml",
                                                    exact_duration)
        out += [(n, "vectorized", cfg), (n, "exact", short)]
    return out


def _inprocess(row: SimRow, cfg_path: Path, tmp: Path, repeat: int, summarize_limit: int
               ) -> None:
    from swarm.analysis.metrics import summarize
    from swarm.config.model import load_config
    from swarm.sim.run import simulate

    exact = row.path == "exact"
    t0 = time.perf_counter()
    cfg = load_config(cfg_path)
    row.phases_s["load"] = time.perf_counter() - t0
    row.backend = "per-robot" if exact else "numba"
    best, traj = float("inf"), None
    for _ in range(1 if exact and row.n >= 100 else repeat):
        t0 = time.perf_counter()
        traj = simulate(cfg, exact=exact)
        best = min(best, time.perf_counter() - t0)
    assert traj is not None
    row.inproc_sim_s = best
    t0 = time.perf_counter()
    traj.save(tmp / "inproc.npz")
    row.phases_s["save"] = time.perf_counter() - t0
    if row.n * (row.n - 1) // 2 * (row.ticks + 1) <= summarize_limit:  # pair-ticks
        t0 = time.perf_counter()
        summarize(traj)
        row.phases_s["summarize"] = time.perf_counter() - t0


def _fmt(x: float | None, spec: str) -> str:
    return "—" if x is None else format(x, spec)


def table_of(rows: list[SimRow]) -> str:
    head = (f"{'N':>5} {'path':<11} {'backend':<9} {'ticks':>6} {'in-proc sim':>12} "
            f"{'steps/s':>11} {'command':>9} {'steps/s':>11} {'sim part':>9} {'load':>6} "
            f"{'save':>6} {'summary':>8}")
    return "\n".join([head, "-" * len(head)] + [
        f"{r.n:>5} {r.path:<11} {r.backend:<9} {r.ticks:>6} "
        f"{_fmt(r.inproc_sim_s, '11.3f')}s {_fmt(r.inproc_rate, '11,.0f')} "
        f"{_fmt(r.command_s, '8.2f')}s {_fmt(r.command_rate, '11,.0f')} "
        f"{_fmt(r.command_sim_s, '8.2f')}s {_fmt(r.phases_s.get('load'), '5.2f')}s "
        f"{_fmt(r.phases_s.get('save'), '5.2f')}s {_fmt(r.phases_s.get('summarize'), '7.2f')}s"
        for r in rows])


def measure(sizes: list[int], *, repeat: int = 3, exact_duration: float = 1.0,
            summarize_limit: int = 10**12, command: bool = True) -> list[SimRow]:
    """Every case of ``sizes``, each path timed in-process and (``command``) as the whole
    command, after one warm-up command (the numba cache)."""
    from swarm.config.model import load_config

    rows: list[SimRow] = []
    with tempfile.TemporaryDirectory(prefix="sim_speed_") as d:
        tmp = Path(d)
        warm = _with_duration(ROOT / "configs" / "one_leader.toml", tmp / "warm.toml", 0.1)
        _run([SWARM, "sim", str(warm), "-o", str(tmp / "warm.npz"), "--no-progress"], tmp)
        for n, path, cfg_path in _cases(sizes, tmp, exact_duration):
            cfg = load_config(cfg_path)
            row = SimRow(n=n, path=path, config=str(cfg_path), ticks=cfg.steps,
                         robot_steps=cfg.steps * len(cfg.robots))
            print(f"N = {n}, {path}: {cfg.steps} ticks ...", file=sys.stderr, flush=True)
            _inprocess(row, cfg_path, tmp, repeat, summarize_limit)
            if command:
                row.command_s, out = _run([SWARM, "sim", str(cfg_path), "-o", str(tmp / "cmd.npz"),
                                           "--no-progress", *(["--exact"] if path == "exact"
                                                              else [])], tmp)
                m = _SIM_LINE.search(out)
                row.command_sim_s = float(m.group(2)) if m else None
            rows.append(row)
    return rows


def _ratios(rows: list[SimRow]) -> list[dict[str, Any]]:
    out = []
    for n in sorted({r.n for r in rows}):
        vec = next((r for r in rows if r.n == n and r.path == "vectorized"), None)
        ex = next((r for r in rows if r.n == n and r.path == "exact"), None)
        if vec is None or ex is None:
            continue
        item: dict[str, Any] = {"n": n}
        if vec.inproc_rate and ex.inproc_rate:
            item["inproc_speedup"] = vec.inproc_rate / ex.inproc_rate
        if vec.command_rate and ex.command_rate:
            item["command_speedup"] = vec.command_rate / ex.command_rate
        if n in (100, 1000):
            item["target_robot_steps_per_s"] = TARGET
            item["command_meets_target"] = bool(vec.command_rate and vec.command_rate >= TARGET)
            item["inproc_meets_target"] = bool(vec.inproc_rate and vec.inproc_rate >= TARGET)
        out.append(item)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.sim_speed",
                                 description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--sizes", default="3,100,1000")
    ap.add_argument("--repeat", type=int, default=3, help="in-process runs (best of)")
    ap.add_argument("--exact-duration", type=float, default=1.0,
                    help="simulated seconds of the exact path at N = 1000")
    ap.add_argument("--skip-summarize-over", type=int, default=10**12,
                    help="skip the in-process summary above this many pair-ticks (it is "
                         "O(ticks N²): 10^9 pair-ticks at N = 1000, 20 s)")
    ap.add_argument("--no-command", action="store_true", help="in-process figures only")
    ap.add_argument("-o", "--output", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    load0, started = os.getloadavg(), time.time()
    rows = measure([int(s) for s in args.sizes.split(",")], repeat=args.repeat,
                   exact_duration=args.exact_duration, summarize_limit=args.skip_summarize_over,
                   command=not args.no_command)
    table, ratios = table_of(rows), _ratios(rows)
    print(table + "\n")
    verdict = {True: "met", False: "missed"}
    for x in ratios:
        print("  ".join([f"N = {x['n']}:"] + [text for key, text in (
            ("inproc_speedup", f"vectorized/exact in-process x{x.get('inproc_speedup', 0):,.1f}"),
            ("command_speedup", f"command x{x.get('command_speedup', 0):,.1f}"),
            ("command_meets_target", f"target 10^6/s: command "
             f"{verdict[x.get('command_meets_target', False)]}, in-process "
             f"{verdict[x.get('inproc_meets_target', False)]}")) if key in x]))
    try:
        numba_version: str | None = importlib.import_module("numba").__version__
    except ImportError:
        numba_version = None
    report = {
        "what": "swarm sim robot-steps/s, vectorized vs exact (issue 11)",
        "started": time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(started)),
        "machine": {"cpus": os.cpu_count(), "loadavg_start": load0,
                    "loadavg_end": os.getloadavg(), "python": platform.python_version(),
                    "numpy": importlib.import_module("numpy").__version__,
                    "numba": numba_version},
        "rows": [{**asdict(r), "command_rate": r.command_rate, "inproc_rate": r.inproc_rate}
                 for r in rows],
        "ratios": ratios, "table": table}
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    print(f"\nwrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
