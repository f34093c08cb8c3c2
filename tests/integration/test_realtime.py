"""Realtime mode: paced by the wall clock, latest-value, and still the paper's result."""

from __future__ import annotations

import time
from pathlib import Path

from swarm.metrics import summarize
from swarm.trajectory import Trajectory

from .conftest import CONFIGS, UpRun, variant

TIME_SCALE = 3.0
DURATION = 60.0


def test_realtime_two_leaders_is_paced_and_settles(tmp_path: Path, up_runs: list[UpRun]):
    cfg_path = variant(CONFIGS / "two_leaders.toml", tmp_path / "rt.toml",
                       run={"duration": DURATION, "mode": "realtime"},
                       tables=f"[realtime]\ntime_scale = {TIME_SCALE}\ncontrol_rate = 50.0\n")
    run = UpRun(cfg_path, tmp_path / "run", "--no-record")
    up_runs.append(run)
    run.wait_for(r"^all \d+ roles live")
    start = time.monotonic()
    assert run.finish() == 0, run.output
    wall = time.monotonic() - start
    assert wall >= 0.95 * DURATION / TIME_SCALE, "realtime must not run ahead of the clock"
    s = summarize(Trajectory.load(run.out / "trajectory.npz"))
    assert s.settle_time is not None and s.min_distance > s.c, run.output
    assert s.orientation_error is not None and s.orientation_error[0] < 0.3
