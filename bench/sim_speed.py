"""``swarm sim`` speed (``python -m bench --only sim``): robot-steps/s of the compiled fast
path against the exact one, for N = 3 (configs/two_leaders.toml, 120 s), N = 100 and
N = 1000 (``swarm gen N --seed 1 --duration 20``; the exact path at N = 1000 runs 1 s).

Each path is timed twice, after one warm-up command (numba's cache):

* **command**: the whole ``swarm sim CONFIG -o OUT --no-progress [--exact]`` in a fresh
  process, start-up included (Python, imports, config, numba's start where it is used, the
  sim, the trajectory file, the summary); beside it the sim's own share as the command
  prints it ("ticks in X s wall", numba's start included);
* **in-process**: ``simulate`` alone, warm (best of ``repeat``), and the command's other
  phases in-process (load, save, summarize), to say where its time goes.
"""

from __future__ import annotations

import importlib.metadata
import math
import re
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from swarm.config.model import load_config

from .harness import ROOT, SWARM
from .results import SimRow

T = TypeVar("T")
TARGET = 1e6  # robot-steps/s, issue 11, N = 100 and N = 1000, start-up included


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


def _timed(fn: Callable[[], T]) -> tuple[float, T]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def _inprocess(row: SimRow, tmp: Path, repeat: int) -> None:
    """``simulate`` warm, the best of ``repeat`` (the exact path from N = 100: once), and the
    command's other phases, in this process."""
    from swarm.analysis.metrics import summarize  # numba's kernel: not in every bench process
    from swarm.sim.run import simulate

    exact, best = row.path == "exact", math.inf
    row.phases_s["load"], cfg = _timed(lambda: load_config(row.config))
    for _ in range(1 if exact and row.n >= 100 else repeat):
        t, traj = _timed(lambda: simulate(cfg, exact=exact))
        best = min(best, t)
    row.inproc_sim_s = best
    row.phases_s["save"], _ = _timed(lambda: traj.save(tmp / "inproc.npz"))
    row.phases_s["summarize"], _ = _timed(lambda: summarize(traj))


def measure(sizes: list[int], *, repeat: int = 3, machine: dict[str, Any] | None = None
            ) -> list[SimRow]:
    """Every N of ``sizes`` on both paths, in-process and as the whole command (the package
    versions that say which compiled path ran go into ``machine``)."""
    if machine is not None:
        machine |= {p: importlib.metadata.version(p) for p in ("numpy", "numba")}
    rows: list[SimRow] = []
    with tempfile.TemporaryDirectory(prefix="sim_speed_") as d:
        tmp = Path(d)
        warm = _with_duration(ROOT / "configs" / "one_leader.toml", tmp / "warm.toml", 0.1)
        _run([SWARM, "sim", str(warm), "-o", str(tmp / "warm.npz"), "--no-progress"], tmp)
        for n in sizes:
            cfg_path = ROOT / "configs" / "two_leaders.toml"
            if n != 3:
                cfg_path = tmp / f"g{n}.toml"
                _run([SWARM, "gen", str(n), "--seed", "1", "--duration", "20", "-o",
                      str(cfg_path)], tmp)
            for path in ("vectorized", "exact"):
                if path == "exact" and n > 100:
                    cfg_path = _with_duration(cfg_path, tmp / f"g{n}_short.toml", 1.0)
                cfg = load_config(cfg_path)
                row = SimRow(n=n, path=path, config=str(cfg_path), ticks=cfg.steps,
                             robot_steps=cfg.steps * len(cfg.robots),
                             backend="per-robot" if path == "exact" else "numba")
                _inprocess(row, tmp, repeat)
                row.command_s, out = _run([SWARM, "sim", str(cfg_path), "-o",
                                           str(tmp / "cmd.npz"), "--no-progress",
                                           *(["--exact"] if path == "exact" else [])], tmp)
                m = re.search(r"^(\d+) ticks in ([\d.]+) s wall", out, re.M)
                row.command_sim_s = float(m.group(2)) if m else None
                rows.append(row)
    return rows


def speedups(rows: list[SimRow]) -> list[str]:
    """Per N: vectorized over exact, in-process and as the command; the 10^6/s target."""
    out = []
    for n in dict.fromkeys(r.n for r in rows):
        vec, ex = (next((r for r in rows if r.n == n and r.path == p), None)
                   for p in ("vectorized", "exact"))
        if vec is None or ex is None:
            continue
        words = [f"N = {n}:"]
        if vec.inproc_rate and ex.inproc_rate:
            words.append(f"vectorized/exact in-process x{vec.inproc_rate / ex.inproc_rate:,.1f}")
        if vec.command_rate and ex.command_rate:
            words.append(f"command x{vec.command_rate / ex.command_rate:,.1f}")
        if n in (100, 1000):
            words.append(f"target 10^6/s: command {_met(vec.command_rate)}, in-process "
                         f"{_met(vec.inproc_rate)}")
        out.append("  ".join(words))
    return out


def _met(rate: float | None) -> str:
    return "met" if rate and rate >= TARGET else "missed"
