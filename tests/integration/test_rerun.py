"""A second `swarm up` into the same --out replaces the first run's files with --overwrite."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from swarm.sim.trajectory import Trajectory

from ..conftest import CONFIGS, ROOT
from .conftest import variant


def test_a_second_run_in_the_same_out_directory_starts_and_replaces_the_first(tmp_path: Path):
    cfg = variant(CONFIGS / "two_leaders.toml", tmp_path / "short.toml", run={"duration": 1.0})
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "launcher.cli", "up", str(cfg), "--out", str(out),
           "--no-progress", "--overwrite"]
    for _ in range(2):
        done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=120)
        assert done.returncode == 0, done.stdout + done.stderr
        assert len(Trajectory.load(out / "trajectory.npz").t) == 101
