"""A crashed agent is restarted by its launcher ([launch] restart) and its robot rejoins."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import numpy as np
import pytest

from swarm.config.model import load_config
from swarm.sim.trajectory import Trajectory

from ..conftest import CONFIGS
from .conftest import UpRun, variant
from .test_failures import _events
from .test_lockstep import _roles_of


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_a_killed_agent_is_restarted_and_its_robot_rejoins(tmp_path: Path, up_runs: list[UpRun],
                                                           mode: str):
    tables = '[launch]\nrestart = "on-failure"\nmax_restarts = 2\nbackoff = 0.5\n'
    if mode == "realtime":
        tables += "[realtime]\ntime_scale = 2.0\n"
    # Lockstep runs as fast as it can: the restart (backoff + a Python start-up, seconds on a
    # loaded machine) must fit in the ticks left after the kill, with room to spare.
    duration = 60.0 if mode == "lockstep" else 20.0
    cfg_path = variant(CONFIGS / "two_leaders.toml", tmp_path / "r.toml",
                       run={"duration": duration, "mode": mode}, tables=tables)
    run = UpRun(cfg_path, tmp_path / "run")
    up_runs.append(run)
    run.wait_for(r"^all \d+ roles live")
    run.wait_tick(300)
    victim = _roles_of(run.proc.pid)["agent 3"][0]
    os.kill(victim, signal.SIGKILL)
    run.wait_for(rf"agent 3 \(pid {victim}\) was killed by SIGKILL; restarting it \(1 of 2\)")
    assert run.finish() == 0, run.output
    ev = _events(run.output)
    assert ev["robot_lost"] == 1 and ev["robot_rejoined"] == 1, run.output
    assert not any(ln.startswith("error:") for ln in run.lines), run.output
    traj = Trajectory.load(run.out / "trajectory.npz")
    assert len(traj.t) == load_config(cfg_path).steps + 1
    moving = np.any(traj.poses[1:, 2] != traj.poses[:-1, 2], axis=-1)
    still = np.nonzero(~moving)[0]
    after_kill = still[still >= 300]  # (realtime: still before its first commands, too)
    assert after_kill.size and after_kill[-1] < len(moving) - 100  # stood still, moved again
    assert lockstep_ok(mode, still)
    assert (run.out / "roles" / "agent-3.log").exists()


def lockstep_ok(mode: str, still: np.ndarray) -> bool:
    """In lockstep robot 3 moves from the first tick until it is killed."""
    return mode != "lockstep" or bool(still[0] >= 300)
