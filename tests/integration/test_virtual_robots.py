"""Virtual robots beside real ones: `swarm up configs/turtlebots_plus_virtual.toml` drives the
stand-in fleet's three TurtleBots (tests/fleet: Jazzy TurtleBot 3 on rmw_zenoh, eclipse-zenoh
1.6.2, on its own router) and simulates nine more in the world, as one 12-robot formation;
every role is a real process; once ideal, once with [realism]'s plant terms on the virtual robots.
Waits are on printed lines and process ends."""

from __future__ import annotations

import itertools
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bus.session import free_port
from runlog.logfile import read_log
from runlog.readback import logged_messages
from swarm.config.model import load_config
from swarm.config.ros2 import PlantKind
from swarm.sim.trajectory import Trajectory
from swarm.wire.messages import WheelCommand

from ..conftest import CONFIGS, ROOT
from .conftest import UpRun
from .test_ros2 import FleetRun, _moving, fleets, robot_python  # noqa: F401  (the fixtures)

DURATION = 30.0  # s: the formation is formed by 20 s (`swarm sim`: configs/ comment)


REALISM = "[realism]\npose_sigma = 1.0\nwheel_lag = 0.08\nslip = 0.05\n"
"""Sensing and actuation terms, which act on the virtual robots only."""


def _config(tmp: Path, port: int, extra: str) -> Path:
    text = (CONFIGS / "turtlebots_plus_virtual.toml").read_text()
    text = re.sub(r"(?m)^connect = .*$", f'connect = ["tcp/127.0.0.1:{port}"]', text)
    text = re.sub(r"(?m)^duration = .*$", f"duration = {DURATION}", text)
    path = tmp / "tpv.toml"
    path.write_text(text + extra)
    return path


def run_beside_fleet(path: Path, tmp: Path, python: Path, started: list[FleetRun],
                     up_runs: list[UpRun]) -> tuple[UpRun, dict]:
    """``swarm up`` of ``path`` with the stand-in fleet (on the robots' ``python``) playing its
    real robots, both to their ends: the run (exited 0) and the fleet's report."""
    fleet = FleetRun(path, tmp, python)
    started.append(fleet)
    run = UpRun(path, tmp / "run")
    up_runs.append(run)
    assert run.finish() == 0, run.output
    return run, fleet.finish()


@pytest.mark.slow
@pytest.mark.parametrize("extra", ["", REALISM], ids=["ideal", "realism"])
def test_three_turtlebots_and_nine_virtual_robots_form_one_formation(
        extra: str, tmp_path: Path, fleets: list[FleetRun], up_runs: list[UpRun],  # noqa: F811
        robot_python: Path):  # noqa: F811
    port = free_port()
    path = _config(tmp_path, port, extra)
    cfg = load_config(path)
    real, virtual = cfg.robot_ids_on(PlantKind.ROS2), cfg.robot_ids_on(PlantKind.SIM)
    assert (real, len(virtual)) == ([1, 2, 3], 9)
    run, rep = run_beside_fleet(path, tmp_path, robot_python, fleets, up_runs)
    print("\n".join(run.lines[-16:-13]))

    # The fleet played the real robots only; each was driven, and stopped at the end.
    assert sorted(map(int, rep["robots"])) == real
    for robot, r in rep["robots"].items():
        assert _moving(r["commands"], 0.0), robot
        assert r["last_command"] == [0.0, 0.0], robot

    traj = Trajectory.load(run.out / "trajectory.npz")
    assert traj.robot_ids.tolist() == real + virtual
    # The real robots' states were their own poses: where the fleet has them at the end
    # (less what a Burger coasts after its last zero: its 0.1 s lag at 22 cm/s at most).
    for k, i in enumerate(real):
        np.testing.assert_allclose(traj.poses[-1, k, :2], rep["robots"][str(i)]["pose"],
                                   atol=3.0)
    assert np.abs(traj.poses[-1, 3:, :2] - traj.poses[0, 3:, :2]).max() > 50.0  # virtual moved
    if extra:  # the virtual robots were told noisy poses; a real robot's reading is its truth
        assert traj.sensed is not None
        assert (traj.sensed[:, 3:, :2] != traj.poses[:, 3:, :2]).all()
        np.testing.assert_array_equal(traj.sensed[:, :3], traj.poses[:, :3])
    else:
        assert traj.sensed is None

    # One formation: each robot's nearest neighbour at r_d (within the band), real or
    # virtual; the bonds (< 1.5 r_d) join all twelve; never a pair within c over the run.
    p, xy = cfg.potential, traj.poses[:, :, :2]
    d = np.linalg.norm(xy[:, :, None] - xy[:, None, :], axis=-1)
    d[:, np.arange(12), np.arange(12)] = np.inf
    nearest = d[-1].min(axis=1)
    assert np.all(np.abs(nearest - p.r_d) <= p.band_halfwidth), nearest.round(1)
    joined, frontier = {0}, [0]
    while frontier:
        a = frontier.pop()
        for b in np.flatnonzero(d[-1, a] < 1.5 * p.r_d):
            if b not in joined:
                joined.add(int(b))
                frontier.append(int(b))
    assert len(joined) == 12, d[-1].round(0)
    assert d.min() > p.c

    # Real and virtual robots are each other's peers within R_s: each real robot's
    # commands were computed from virtual neighbours, and virtual ones' from real ones.
    log = read_log(run.out / "log.mcap")
    peers: dict[int, set[int]] = {i: set() for i in cfg.robot_ids}
    for msg in logged_messages(log):
        if isinstance(msg, WheelCommand):
            peers[msg.id].update(msg.neighbours)
    for i in real:
        assert peers[i] & set(virtual), (i, peers[i])
    assert any(peers[i] & set(real) for i in virtual), peers
    # Never a pair that never came within R_s (with what a peer's pose may lag in realtime,
    # peer_timeout at top speed, each way).
    lag = 2 * cfg.realtime.peer_timeout * cfg.robot.max_speed
    for (ka, a), (kb, b) in itertools.combinations(enumerate(cfg.robot_ids), 2):
        if (d[:, ka, kb] > p.R_s + lag).all():
            assert b not in peers[a] and a not in peers[b], (a, b)

    # The log says which robots were real.
    info = subprocess.run([sys.executable, "-m", "launcher.cli", "log", "info",
                           str(run.out / "log.mcap")], capture_output=True, text=True, cwd=ROOT)
    assert info.returncode == 0, info.stderr
    assert ("robots: 3 real (ros2): 1, 2, 3; 9 virtual (sim): 4, 5, 6, 7, 8, 9, 10, 11, 12"
            in info.stdout.splitlines()), info.stdout
    assert log.metadata["swarm.plant"] == {"real": "[1,2,3]", "virtual": "[4,5,6,7,8,9,10,11,12]"}
    # The real robots' own odometry is in the log as they sent it (CDR), and nothing under a
    # virtual robot's topic names.
    cdr = {ch.topic for ch in log.channels.values() if ch.message_encoding == "cdr"}
    assert all(log.counts[cfg.ros2.pose_topic_of(i)] > 10 for i in real), log.counts
    assert not cdr & {cfg.ros2.pose_topic_of(i) for i in virtual}, cdr
