"""``swarm sim`` speed: robot-steps/s of the vectorized path against the exact one.

For N = 3 (configs/two_leaders.toml, 120 s), N = 100 and N = 1000 (``swarm gen N --seed 1
--duration 20``), each path is timed twice in the same run:

* **command**: the whole ``swarm sim CONFIG -o OUT --no-progress [--exact]`` in a fresh
  process (subprocess), start-up included — Python, imports, config, numba's start where it
  is used, the sim, saving the trajectory and the summary. Beside it, the sim's own share
  as the command prints it ("ticks in X s wall", numba's start included).
* **in-process**: ``swarm.sim.run.simulate`` alone, warm (best of ``--repeat``), and the other
  phases of the command in-process (load, save, summarize) to say where the command's time
  goes.

``python -m bench --only sim`` runs the same measurement as one of its sections, with the
targets. The exact path at N = 1000 runs a short duration only (``--exact-duration``, 1 s). Ratios
(vectorized / exact, robot-steps/s) are of figures measured in this run. The numba cache is
warmed first (the very first run on a machine compiles, a few seconds). Prints a table and
writes ``bench/results/sim_speed.json``.

    python bench/sim_speed.py [--sizes 3,100,1000] [--repeat 3] [--skip-summarize-over 200000000]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["TARGET", "Row", "measure", "table_of"]

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "results" / "sim_speed.json"
TARGET = 1e6  # robot-steps/s, issue 11, N = 100 and N = 1000, start-up included
_SIM_LINE = re.compile(r"^(\d+) ticks in ([\d.]+) s wall", re.M)


@dataclass
class Row:
    n: int
    path: str  # "vectorized" or "exact"
    config: str
    ticks: int
    robot_steps: int
    command_s: float | None = None
    command_sim_s: float | None = None
    inproc_sim_s: float | None = None
    phases_s: dict[str, float] = field(default_factory=dict)
    backend: str = ""

    @property
    def command_rate(self) -> float | None:
        return self.robot_steps / self.command_s if self.command_s else None

    @property
    def inproc_rate(self) -> float | None:
        return self.robot_steps / self.inproc_sim_s if self.inproc_sim_s else None


def _swarm() -> list[str]:
    exe = shutil.which("swarm", path=str(Path(sys.executable).parent)) or shutil.which("swarm")
    return [exe] if exe else [sys.executable, "-m", "launcher.cli"]


def _run(cmd: list[str], cwd: Path) -> tuple[float, str]:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr}")
    return wall, proc.stdout


def _with_duration(src: Path, dst: Path, duration: float) -> Path:
    text = re.sub(r"(?m)^duration = [\d.]+", f"duration = {duration:g}",
                  src.read_text(encoding="utf-8"), count=1)
    dst.write_text(text, encoding="utf-8")
    return dst


def _configs(sizes: list[int], tmp: Path, exact_duration: float) -> list[tuple[int, str, Path]]:
    """(N, path, config) for every case."""
    out: list[tuple[int, str, Path]] = []
    for n in sizes:
        if n == 3:
            cfg = ROOT / "configs" / "two_leaders.toml"
            out += [(3, "vectorized", cfg), (3, "exact", cfg)]
            continue
        cfg = tmp / f"g{n}.toml"
        _run([*_swarm(), "gen", str(n), "--seed", "1", "--duration", "20", "-o", str(cfg)], tmp)
        out.append((n, "vectorized", cfg))
        out.append((n, "exact", cfg if n <= 100 else
                    _with_duration(cfg, tmp / f"g{n}_short.toml", exact_duration)))
    return out


def _inprocess(row: Row, cfg_path: Path, tmp: Path, repeat: int, summarize_limit: int) -> None:
    from swarm.analysis.metrics import summarize
    from swarm.config.model import load_config
    from swarm.sim.run import simulate

    exact = row.path == "exact"
    t0 = time.perf_counter()
    cfg = load_config(cfg_path)
    row.phases_s["load"] = time.perf_counter() - t0
    row.backend = "per-robot" if exact else "numba"
    best = float("inf")
    traj = None
    for _ in range(1 if exact and row.n >= 100 else repeat):
        t0 = time.perf_counter()
        traj = simulate(cfg, exact=exact)
        best = min(best, time.perf_counter() - t0)
    assert traj is not None
    row.inproc_sim_s = best
    t0 = time.perf_counter()
    traj.save(tmp / "inproc.npz")
    row.phases_s["save"] = time.perf_counter() - t0
    pairs_ticks = row.n * (row.n - 1) // 2 * (row.ticks + 1)
    if pairs_ticks <= summarize_limit:
        t0 = time.perf_counter()
        summarize(traj)
        row.phases_s["summarize"] = time.perf_counter() - t0


def _command(row: Row, cfg_path: Path, tmp: Path) -> None:
    cmd = [*_swarm(), "sim", str(cfg_path), "-o", str(tmp / "cmd.npz"), "--no-progress"]
    wall, out = _run(cmd + (["--exact"] if row.path == "exact" else []), tmp)
    row.command_s = wall
    m = _SIM_LINE.search(out)
    row.command_sim_s = float(m.group(2)) if m else None


def _fmt(x: float | None, spec: str) -> str:
    return "—" if x is None else format(x, spec)


def table_of(rows: list[Row]) -> str:
    head = (f"{'N':>5} {'path':<11} {'backend':<9} {'ticks':>6} {'in-proc sim':>12} "
            f"{'steps/s':>11} {'command':>9} {'steps/s':>11} {'sim part':>9} {'load':>6} "
            f"{'save':>6} {'summary':>8}")
    lines = [head, "-" * len(head)]
    for r in rows:
        ph = r.phases_s
        lines.append(
            f"{r.n:>5} {r.path:<11} {r.backend:<9} {r.ticks:>6} "
            f"{_fmt(r.inproc_sim_s, '11.3f')}s {_fmt(r.inproc_rate, '11,.0f')} "
            f"{_fmt(r.command_s, '8.2f')}s {_fmt(r.command_rate, '11,.0f')} "
            f"{_fmt(r.command_sim_s, '8.2f')}s {_fmt(ph.get('load'), '5.2f')}s "
            f"{_fmt(ph.get('save'), '5.2f')}s {_fmt(ph.get('summarize'), '7.2f')}s")
    return "\n".join(lines)


def _ratios(rows: list[Row]) -> list[dict[str, Any]]:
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


def measure(sizes: list[int], *, repeat: int = 3, exact_duration: float = 1.0,
            summarize_limit: int = 10**12, command: bool = True) -> list[Row]:
    """Every case of ``sizes``, each path timed in-process and (``command``) as the whole
    command, after one warm-up command (the numba cache)."""
    from swarm.config.model import load_config

    rows: list[Row] = []
    with tempfile.TemporaryDirectory(prefix="sim_speed_") as d:
        tmp = Path(d)
        warm = _with_duration(ROOT / "configs" / "one_leader.toml", tmp / "warm.toml", 0.1)
        _run([*_swarm(), "sim", str(warm), "-o", str(tmp / "warm.npz"), "--no-progress"], tmp)
        for n, path, cfg_path in _configs(sizes, tmp, exact_duration):
            cfg = load_config(cfg_path)
            row = Row(n=n, path=path, config=str(cfg_path), ticks=cfg.steps,
                      robot_steps=cfg.steps * len(cfg.robots))
            print(f"N = {n}, {path}: {cfg.steps} ticks ...", file=sys.stderr, flush=True)
            _inprocess(row, cfg_path, tmp, repeat, summarize_limit)
            if command:
                _command(row, cfg_path, tmp)
            rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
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
    sizes = [int(s) for s in args.sizes.split(",")]

    load0 = os.getloadavg()
    started = time.time()
    rows = measure(sizes, repeat=args.repeat, exact_duration=args.exact_duration,
                   summarize_limit=args.skip_summarize_over, command=not args.no_command)
    table = table_of(rows)
    ratios = _ratios(rows)
    print(table)
    print()
    for item in ratios:
        parts = [f"N = {item['n']}:"]
        if "inproc_speedup" in item:
            parts.append(f"vectorized/exact in-process x{item['inproc_speedup']:,.1f}")
        if "command_speedup" in item:
            parts.append(f"command x{item['command_speedup']:,.1f}")
        if "command_meets_target" in item:
            verdict = {True: "met", False: "missed"}
            parts.append(f"target 10^6/s: command {verdict[item['command_meets_target']]}, "
                         f"in-process {verdict[item['inproc_meets_target']]}")
        print("  ".join(parts))
    import importlib

    import numpy

    try:
        numba_version: str | None = importlib.import_module("numba").__version__
    except ImportError:
        numba_version = None
    report = {
        "what": "swarm sim robot-steps/s, vectorized vs exact (issue 11)",
        "started": time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(started)),
        "machine": {"cpus": os.cpu_count(), "loadavg_start": load0,
                    "loadavg_end": os.getloadavg(), "python": platform.python_version(),
                    "numpy": numpy.__version__, "numba": numba_version},
        "rows": [{**asdict(r), "command_rate": r.command_rate, "inproc_rate": r.inproc_rate}
                 for r in rows],
        "ratios": ratios,
        "table": table,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    print(f"\nwrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.exit(main())
