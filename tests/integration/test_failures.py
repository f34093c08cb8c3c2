"""Switching, failures and bad input in a distributed run."""

from __future__ import annotations

import os
import re
import signal
from pathlib import Path

import numpy as np

from swarm.config import load_config
from swarm.sim import simulate
from swarm.trajectory import Trajectory

from .conftest import CONFIGS, UpRun, variant
from .test_lockstep import _roles_of


def _events(output: str) -> dict[str, int]:
    line = next(ln for ln in output.splitlines() if ln.startswith("events: "))
    return {k: int(n) for k, n in re.findall(r"(\w+) (\d+)", line)}


def test_peer_leaves_Rs_and_reenters(tmp_path: Path, up_runs: list[UpRun]):
    cfg_path = CONFIGS / "leave_and_return.toml"
    run = UpRun(cfg_path, tmp_path / "run", "--no-record")
    up_runs.append(run)
    assert run.finish() == 0, run.output
    traj = Trajectory.load(run.out / "trajectory.npz")
    d = np.linalg.norm(traj.poses[:, 0, :2] - traj.poses[:, 1, :2], axis=1)
    near = d < load_config(cfg_path).potential.R_s
    switches = np.nonzero(near[1:] != near[:-1])[0]
    assert len(switches) == 2 and near[0] and not near[switches[0] + 1] and near[-1]
    # Each agent reports the pair joining at tick 0, leaving, and joining again.
    ev = _events(run.output)
    assert ev["peer_join"] == 4 and ev["peer_leave"] == 2, run.output
    # Out of range and without a leader, robot 2 stands exactly still.
    out = slice(switches[0] + 2, switches[1])
    assert np.all(traj.poses[out, 1] == traj.poses[switches[0] + 2, 1])
    np.testing.assert_allclose(traj.poses, simulate(load_config(cfg_path)).poses, atol=1e-9)


def test_killed_agent_is_stopped_and_garbage_is_ignored(tmp_path: Path, up_runs: list[UpRun]):
    cfg_path = variant(CONFIGS / "two_leaders.toml", tmp_path / "k.toml", run={"duration": 30.0})
    run = UpRun(cfg_path, tmp_path / "run", "--no-record")
    up_runs.append(run)
    run.wait_for(r"^all \d+ roles live")
    run.wait_tick(300)
    for key in (run.keys.cmd(1), run.keys.pose((0, 0), 2), run.keys.state(3)):
        run.session.put(key, b"\xff\x00 not json")
        run.session.put(key, b'{"id": "one"}')
    run.wait_tick(600)
    victim = _roles_of(run.proc.pid)["agent 3"][0]
    os.kill(victim, signal.SIGKILL)
    code = run.finish()
    assert code != 0
    assert f"agent 3 (pid {victim}) was killed by SIGKILL" in run.output
    ev = _events(run.output)
    assert ev["robot_lost"] == 1
    # world: 2 bad commands; agent 1: 2 bad poses (on its cell); agent 3: 2 bad states.
    assert ev["malformed"] >= 4, run.output
    assert "run ended at tick" not in run.output  # the others went on to the end
    traj = Trajectory.load(run.out / "trajectory.npz")
    moving = np.any(traj.poses[1:] != traj.poses[:-1], axis=-1)
    stopped_from = int(np.nonzero(moving[:, 2])[0][-1]) + 1
    assert 600 <= stopped_from < traj.poses.shape[0] - 100
    assert moving[stopped_from:, :2].all()  # robots 1 and 2 keep tracking their leaders
