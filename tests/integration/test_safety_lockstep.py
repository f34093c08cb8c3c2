"""The safety filter in a real lockstep run (one OS process per robot over Zenoh): the same
poses and verdicts as ``swarm sim`` bit for bit while it intervenes — between robots
(head_on) and against an obstacle (obstacle_safety) — every filtered command in the log with
its nominal (u, ω), recomputed by ``swarm replay --verify``, counted by the summary and
``swarm log info``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from runlog.logfile import read_log
from swarm.analysis.metrics import summarize
from swarm.analysis.obstacles import clearances
from swarm.config.model import load_config
from swarm.sim.run import simulate
from swarm.sim.trajectory import Trajectory
from swarm.wire.codec import decode
from swarm.wire.messages import WheelCommand

from .conftest import CONFIGS, ROOT, UpRun, variant


def _swarm(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "launcher.cli", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize(("name", "duration"), [
    ("head_on", 8.0),  # two robots braking for each other
    ("obstacle_safety", 28.0),  # robot 1 held off the disc from t = 23.2 s to 27.0 s
])
def test_filtered_lockstep_equals_swarm_sim_and_verifies(
        name: str, duration: float, tmp_path: Path, up_runs: list[UpRun]) -> None:
    cfg_path = variant(CONFIGS / f"{name}.toml", tmp_path / f"{name}.toml",
                       run={"duration": duration})
    run = UpRun(cfg_path, tmp_path / "run")
    up_runs.append(run)
    assert run.finish() == 0, run.output
    traj = Trajectory.load(run.out / "trajectory.npz")
    ref = simulate(load_config(cfg_path))
    np.testing.assert_array_equal(traj.poses, ref.poses)  # bit for bit
    assert traj.safety is not None and ref.safety is not None
    np.testing.assert_array_equal(traj.safety, ref.safety)
    s = summarize(traj)
    assert s.safety is not None and s.safety.intervened > 100
    assert s.min_distance >= 35.0
    if traj.config.obstacles:
        assert clearances(traj.config, traj.poses).min() >= 35.0
    assert f"safety filter: {s.safety.intervened} commands changed" in run.output

    log = read_log(run.out / "log.mcap")
    cmds = [decode(WheelCommand, m.data, m.topic) for m in log.messages
            if m.topic.endswith("/cmd")]
    changed = [c for c in cmds if c.intervened]
    # The log also holds the answers to the last tick's states (which move no robot).
    assert len([c for c in changed if c.tick < traj.config.steps]) == s.safety.intervened
    assert all((c.u, c.omega) != (c.nominal_u, c.nominal_omega) for c in changed)
    assert all((c.u, c.omega) == (c.nominal_u, c.nominal_omega) for c in cmds
               if not c.intervened)

    verify = _swarm("replay", "--verify", str(run.out / "log.mcap"))
    assert verify.returncode == 0, verify.stdout + verify.stderr
    info = _swarm("log", "info", str(run.out / "log.mcap"))
    assert info.returncode == 0, info.stderr
    assert f"safety filter: {s.safety.intervened} commands changed (0 stops)" in info.stdout
    assert f"closest approach {s.min_distance:.2f} vs safety radius 35: ok" in info.stdout
