"""A run directory (`swarm up`'s runs/<config>-<run id>/) is accepted wherever a log is."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

from .conftest import ROOT

SWARM = [sys.executable, "-m", "launcher.cli"]


def _swarm(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*SWARM, *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=120)


def test_log_tools_take_a_run_directory(good_log: Path, tmp_path: Path):
    run = tmp_path / "runs" / "two_leaders-abc"
    run.mkdir(parents=True)
    shutil.copy(good_log, run / "log.mcap")
    info = _swarm("log", "info", str(run))
    assert info.returncode == 0, info.stderr
    assert info.stdout.startswith(f"file: {run / 'log.mcap'} (")
    verify = _swarm("replay", "--verify", f"{run}/")
    assert verify.returncode == 0 and verify.stdout.startswith("all "), verify.stdout
    export = _swarm("log", "export", str(run), "--ros2", str(tmp_path / "bag"))
    assert export.returncode == 0, export.stderr


def test_a_directory_without_a_log_is_one_line(tmp_path: Path):
    done = _swarm("log", "info", str(tmp_path))
    assert done.returncode == 1
    assert done.stderr == (f"error: {tmp_path}: a directory with no log.mcap (a run directory "
                           "of swarm up --no-record has a trajectory.npz only)\n")
