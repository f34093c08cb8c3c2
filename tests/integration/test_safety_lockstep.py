"""The safety filter in a real lockstep run (one OS process per robot over Zenoh): the same
poses and verdicts as ``swarm sim`` bit for bit while it intervenes, every filtered command in
the log with its nominal (u, ω), recomputed by ``swarm replay --verify``, counted by the
summary and ``swarm log info``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from runlog.logfile import read_log
from swarm.analysis.metrics import summarize
from swarm.config.model import load_config
from swarm.sim.run import simulate
from swarm.sim.trajectory import Trajectory
from swarm.wire.codec import decode
from swarm.wire.messages import WheelCommand

from .conftest import CONFIGS, ROOT, UpRun, variant


def _swarm(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "launcher.cli", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)


def test_head_on_lockstep_equals_swarm_sim_and_verifies(tmp_path: Path, up_runs: list[UpRun]):
    cfg_path = variant(CONFIGS / "head_on.toml", tmp_path / "head_on.toml",
                       run={"duration": 8.0})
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
