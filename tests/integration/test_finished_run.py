"""A finished run is never reported failed for what happens after it finished (issue 28,
finding 4): the launcher does not save the recorder's trajectory a second time (on a disk
that holds the run once, it would fail), and a session close that times out because a
member is paused past the run's end is a warning, not a traceback and exit 1."""

from __future__ import annotations

import contextlib
import os
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from swarm.sim.trajectory import Trajectory

from ..conftest import CONFIGS, swarm
from .conftest import variant


@contextlib.contextmanager
def _tmpfs(where: Path, size: int) -> Iterator[Path]:
    """A tmpfs of ``size`` bytes mounted at ``where`` (root only): a disk that fills."""
    where.mkdir()
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)],
                          capture_output=True, text=True)
    if made.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {made.stderr.strip()}")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=True)


def _used(path: Path) -> int:
    st = os.statvfs(path)
    return (st.f_blocks - st.f_bfree) * st.f_frsize


@pytest.mark.slow
@pytest.mark.skipif(os.geteuid() != 0, reason="mounting a tmpfs needs root")
def test_a_run_that_fits_the_disk_once_is_not_failed_by_a_second_save(tmp_path: Path) -> None:
    cfg = variant(CONFIGS / "two_leaders.toml", tmp_path / "a.toml", run={"duration": 20.0})
    with _tmpfs(tmp_path / "roomy", 256 << 20) as disk:
        first = swarm("up", str(cfg), "--out", str(disk / "run"), "--no-progress")
        assert first.returncode == 0, first.stdout + first.stderr
        used = _used(disk)
        traj = (disk / "run" / "trajectory.npz").stat().st_size
    # Room for the run and half its trajectory again: a second save cannot fit.
    with _tmpfs(tmp_path / "tight", used + traj // 2) as disk:
        done = swarm("up", str(cfg), "--out", str(disk / "run"), "--no-progress")
        assert done.returncode == 0, done.stdout + done.stderr
        assert "cannot write" not in done.stderr
        assert len(Trajectory.load(disk / "run" / "trajectory.npz").t) == 2001
        verify = swarm("replay", "--verify", str(disk / "run" / "log.mcap"))
        assert verify.returncode == 0, verify.stdout + verify.stderr


@pytest.mark.slow
def test_an_agent_paused_past_the_runs_end_leaves_a_finished_run(tmp_path: Path) -> None:
    """The issue's case: a 10 s run, agent 3 paused from t = 2 s for 20 s. The world's close
    then waits for that agent's link; when Zenoh gives up on it (its close timeout) that is
    a warning, and when the link is dropped first (its lease) there is nothing to say: either
    way the run is finished, exit 0, no traceback."""
    cfg = variant(CONFIGS / "two_leaders.toml", tmp_path / "p.toml",
                  run={"duration": 10.0, "mode": "realtime"},
                  tables='[[faults]]\nkind = "pause"\nat = 2.0\nduration = 20.0\n'
                         'target = "agent:3"\n')
    out = tmp_path / "run"
    done = swarm("up", str(cfg), "--out", str(out), "--no-progress")
    assert done.returncode == 0, done.stdout + done.stderr
    world = (out / "roles" / "world.log").read_text()
    assert "Traceback" not in world and "error:" not in world, world
    verify = swarm("replay", "--verify", str(out / "log.mcap"))
    assert verify.returncode == 0, verify.stdout + verify.stderr
