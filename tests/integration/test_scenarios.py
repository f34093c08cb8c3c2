"""`swarm up` in lockstep with a leader on a path and obstacles in the field: real processes,
equal to `swarm sim` bit for bit; the log's scene and its rosbag export draw the obstacles."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from bus.ros2.messages import TYPESTORE
from runlog.logfile import read_log
from runlog.rosbag.export import export
from swarm.analysis.metrics import summarize
from swarm.config.model import load_config
from swarm.sim.run import simulate
from swarm.sim.trajectory import Trajectory

from .conftest import CONFIGS, UpRun, variant


def test_patrol_through_a_gap_in_lockstep_equals_swarm_sim(tmp_path: Path,
                                                           up_runs: list[UpRun]) -> None:
    """The waypoint patrol of configs/patrol_gap.toml through its gap (40 s: the formation
    is between the posts at about t = 23-35 s)."""
    cfg_path = variant(CONFIGS / "patrol_gap.toml", tmp_path / "patrol.toml",
                       run={"duration": 40.0})
    run = UpRun(cfg_path, tmp_path / "run")
    up_runs.append(run)
    assert run.finish() == 0, run.output
    assert "contacts: 0" in run.output
    traj = Trajectory.load(run.out / "trajectory.npz")
    ref = simulate(load_config(cfg_path))
    np.testing.assert_array_equal(traj.poses, ref.poses)  # bit for bit
    np.testing.assert_array_equal(traj.leaders, ref.leaders)
    s = summarize(traj)
    assert s.obstacles is not None and s.obstacles.contacts == 0
    assert s.obstacles.clearance < 80.0, "the formation passed within the posts' reach"
    assert "missed_deadline" not in run.output

    log = read_log(run.out / "log.mcap")
    scene = [m.json() for m in log.messages if m.topic == "/scene/links"]
    drawn = [e for s in scene for e in s["entities"] if e["id"] == "obstacles"]
    assert len(drawn) == 41  # at t = 0, 1, ..., 40 s
    assert not [m for m in log.messages if m.topic == "/events/obstacle_contact"]

    bag = export(run.out / "log.mcap", tmp_path / "bag").path
    with Reader(bag) as reader:
        markers = [TYPESTORE.deserialize_cdr(raw, conn.msgtype)
                   for conn, _, raw in reader.messages() if conn.topic == "/formation/markers"]
    posts = [m for m in markers[-1].markers if m.ns == "obstacles"]
    assert len(posts) == 2
    # In metres, whatever the bag's frame: posts 2.4 m apart, each ring 0.4 m around its centre.
    centres = [np.mean([(p.x, p.y) for p in m.points[:-1]], axis=0) for m in posts]
    assert np.hypot(*(centres[0] - centres[1])) == pytest.approx(2.4, abs=1e-9)
    for m, c in zip(posts, centres, strict=True):
        assert {round(float(np.hypot(p.x - c[0], p.y - c[1])), 9) for p in m.points} == {0.4}
