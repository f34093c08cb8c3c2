"""Switching, failures and bad input in a distributed run."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from swarm.config.model import load_config
from swarm.sim.run import simulate
from swarm.sim.trajectory import Trajectory

from ..conftest import CONFIGS
from .conftest import UpRun, variant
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
    # Garbage on each key from the member that owns it (an outsider is refused by the router).
    for owner, key in ((("agent", 1), run.keys.cmd(1)), (("agent", 2), run.keys.pose((0, 0), 2)),
                       (("world", 0), run.keys.state(3))):
        with run.session_as(owner) as s:
            s.put(key, b"\xff\x00 not json")
            s.put(key, b'{"id": "one"}')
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


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A 3 MB tmpfs: a disk that fills up mid-run (needs root, as CI and dev machines are)."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=3M", "tmpfs", str(mnt)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    yield mnt
    subprocess.run(["umount", str(mnt)], check=True)


def test_disk_full_stops_the_run_cleanly(small_disk: Path, up_runs: list[UpRun]):
    run = UpRun(CONFIGS / "two_leaders.toml", small_disk / "run")
    up_runs.append(run)
    code = run.finish()
    assert code == 1
    assert "the recorder failed: run stopped" in run.output
    assert "No space left on device" in (small_disk / "run" / "roles" / "recorder.log").read_text()
    assert "Traceback" not in run.output
    assert not (small_disk / "run" / "trajectory.npz").exists()  # nothing half-written
    info = subprocess.run([sys.executable, "-m", "launcher.cli", "log", "info",
                           str(small_disk / "run" / "log.mcap")], capture_output=True, text=True)
    assert info.returncode == 0 and "finished: NO" in info.stdout, info.stdout + info.stderr
