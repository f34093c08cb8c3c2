"""A user's controller in `swarm up`: real processes (lockstep) give `swarm sim`'s poses bit for
bit, and the run's log verifies with the controller's commands recomputed from it."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from runlog.logfile import read_metadata
from swarm.config.model import load_config
from swarm.sim.run import simulate
from swarm.sim.trajectory import Trajectory

from .conftest import CONFIGS, ROOT, UpRun, variant


def test_lockstep_with_a_user_controller_equals_swarm_sim_and_its_log_verifies(
        tmp_path: Path, up_runs: list[UpRun]):
    # The example, as a user's own file beside their config (the roles read a copy of the
    # config in the run directory: the file is still found beside the original).
    shutil.copy(ROOT / "examples" / "distance_formation.py", tmp_path / "my_law.py")
    cfg_path = variant(CONFIGS / "distance_formation.toml", tmp_path / "mine.toml",
                       run={"duration": 8.0})
    cfg_path.write_text(cfg_path.read_text().replace(
        "../examples/distance_formation.py:control", "my_law.py:control"))
    cfg = load_config(cfg_path)
    run = UpRun(cfg_path, tmp_path / "run")
    up_runs.append(run)
    assert run.finish() == 0, run.output
    traj = Trajectory.load(run.out / "trajectory.npz")
    ref = simulate(cfg)
    assert traj.poses.shape == ref.poses.shape == (cfg.steps + 1, 4, 3)
    np.testing.assert_array_equal(traj.poses, ref.poses)  # bit for bit
    assert not np.array_equal(traj.poses[-1], traj.poses[0])  # it did move them
    assert "controller_fault" not in run.output and "missed_deadline" not in run.output

    meta = read_metadata(run.out / "log.mcap", "swarm.controller")
    assert meta is not None
    assert meta["function"] == "my_law.py:control"
    assert meta["path"] == str((tmp_path / "my_law.py").resolve())
    assert meta["sha256"] == cfg.controller.source.sha256
    verify = subprocess.run([sys.executable, "-m", "launcher.cli", "replay", "--verify",
                             str(run.out / "log.mcap")], cwd=ROOT, capture_output=True,
                            text=True, timeout=300)
    assert verify.returncode == 0, verify.stdout + verify.stderr
    assert f"all {cfg.steps * 4} commands" in verify.stdout
    assert "controller my_law.py:control" in verify.stdout
