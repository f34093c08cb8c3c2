"""Realtime mode: paced by the wall clock, latest-value, and still the paper's result."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import time
from pathlib import Path

import psutil

from launcher.registry import ROLES
from swarm.analysis.metrics import summarize
from swarm.config.model import load_config
from swarm.sim.trajectory import Trajectory

from ..conftest import CONFIGS, ROOT
from .conftest import UpRun, variant

TIME_SCALE = 3.0
DURATION = 60.0


def test_realtime_two_leaders_is_paced_and_settles(tmp_path: Path, up_runs: list[UpRun]):
    cfg_path = variant(CONFIGS / "two_leaders.toml", tmp_path / "rt.toml",
                       run={"duration": DURATION, "mode": "realtime"},
                       tables=f"[realtime]\ntime_scale = {TIME_SCALE}\ncontrol_rate = 50.0\n")
    run = UpRun(cfg_path, tmp_path / "run", "--no-record")
    up_runs.append(run)
    run.wait_for(r"^all \d+ roles live")
    _check_tick_path_priority(run, load_config(cfg_path).realtime.priority)
    start = time.monotonic()
    assert run.finish() == 0, run.output
    wall = time.monotonic() - start
    assert wall >= 0.95 * DURATION / TIME_SCALE, "realtime must not run ahead of the clock"
    s = summarize(Trajectory.load(run.out / "trajectory.npz"))
    assert s.settle_time is not None and s.min_distance > s.c, run.output
    assert s.orientation_error is not None and s.orientation_error[0] < 0.3


TICK_PATH = {"agent", "world", "leader"}


def _policies(pid: int) -> set[tuple[int, int]]:
    """(policy, priority) of every thread of a process."""
    out = set()
    for th in psutil.Process(pid).threads():
        with contextlib.suppress(ProcessLookupError):  # a thread that ended meanwhile
            out.add((os.sched_getscheduler(th.id), os.sched_getparam(th.id).sched_priority))
    return out


def _permitted(priority: int) -> bool:
    """Whether this OS lets a process of ours take SCHED_FIFO at ``priority``."""
    code = f"from bus.priority import realtime_priority; print(realtime_priority({priority}))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=60, cwd=ROOT).stdout.strip()
    return out == "None"


def _check_tick_path_priority(run: UpRun, priority: int) -> None:
    """Where the OS permits it, every thread of the world, the agents and the leader is
    under SCHED_FIFO at ``[realtime] priority`` (else all stay time-shared); the launcher
    stays time-shared."""
    role_of = {spec.module: spec.name for spec in ROLES}
    tick_path = {(os.SCHED_FIFO, priority)} if _permitted(priority) else {(os.SCHED_OTHER, 0)}
    seen = set()
    for child in psutil.Process(run.proc.pid).children():
        cmd = child.cmdline()
        name = role_of[cmd[cmd.index("-m") + 1]]
        seen.add(name)
        assert _policies(child.pid) == (tick_path if name in TICK_PATH else
                                        {(os.SCHED_OTHER, 0)}), (name, child.pid)
    assert seen == TICK_PATH, seen
    assert _policies(run.proc.pid) == {(os.SCHED_OTHER, 0)}
