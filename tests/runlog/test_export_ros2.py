"""A ROS 2 plant run's log keeps the robots' own messages: every odometry message the robots'
router carried and every velocity command sent, as their CDR bytes on channels named by their
topics (``ros2msg`` schemas); `swarm log info` counts them and `swarm log export --ros2`
copies them verbatim. Real processes: the stand-in fleet (tests/fleet) on its own router,
`swarm up configs/turtlebots.toml` driving it; the log opened in Foxglove Studio 1.48 (the
viewer harness) with zero problems.
"""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import pytest
from rosbags.rosbag2 import Reader

from bus.ros2.messages import TYPESTORE
from runlog.logfile import read_log
from swarm.config.model import load_config

from ..conftest import SWARM
from ..integration.conftest import UpRun, up_runs  # noqa: F401 (the fixture)
from ..integration.test_ros2 import (  # noqa: F401 (the fixtures)
    FleetRun,
    _fleet_and_config,
    fleets,
    robot_python,
)
from .viewer_harness import check, shots_dir

pytestmark = pytest.mark.slow  # the stand-in fleet and a `swarm up` process tree



def test_the_robots_own_messages_are_in_the_log_and_the_bag(
        tmp_path: Path, fleets: list[FleetRun], up_runs: list[UpRun],  # noqa: F811
        viewer_modules: Path, robot_python: Path):  # noqa: F811
    fleet, cfg_path = _fleet_and_config(tmp_path, fleets, robot_python, duration=4.0)
    cfg = load_config(cfg_path)
    run = UpRun(cfg_path, tmp_path / "run")
    up_runs.append(run)
    assert run.finish() == 0, run.output
    received = fleet.finish()["robots"]
    log = read_log(run.out / "log.mcap")
    r = cfg.ros2
    cmd_type = "geometry_msgs/msg/TwistStamped"  # what cmd_type "auto" sends Jazzy's robots
    channels = {ch.topic: ch for ch in log.channels.values()}
    for i in cfg.robot_ids:
        for topic, ros_type in ((r.pose_topic_of(i), r.pose.ros_type),
                                (r.cmd_topic_of(i), cmd_type)):
            ch = channels[topic]
            schema = log.schemas[ch.schema_id]
            assert (ch.message_encoding, schema.encoding, schema.name) == ("cdr", "ros2msg",
                                                                           ros_type)
            assert schema.data.decode() == TYPESTORE.generate_msgdef(ros_type, ros_version=2)[0]
            assert log.counts[topic] > 10, (topic, log.counts[topic])
            for m in (m for m in log.messages if m.topic == topic):
                TYPESTORE.deserialize_cdr(m.data, ros_type)
        # every command the log holds is one the robot received, in order (the zeros sent
        # as the world closes come after the recorder has finished the log)
        logged = [TYPESTORE.deserialize_cdr(m.data, cmd_type)
                  for m in log.messages if m.topic == r.cmd_topic_of(i)]
        logged = [getattr(t, "twist", t) for t in logged]  # Twist or TwistStamped
        got = [(v, w) for _, v, w in received[str(i)]["commands"]]
        # as turtlebot3_node stores them: int32(x * 100), in 0.01 m/s and 0.01 rad/s
        stored = [(math.trunc(t.linear.x * 100) / 100, math.trunc(t.angular.z * 100) / 100)
                  for t in logged]
        assert stored == got[:len(logged)]
        assert len(logged) >= len(got) - 3
    # Foxglove Studio reads the CDR channels with its ROS decoders: zero problems
    res = check(viewer_modules, shots_dir(tmp_path, "ros2_log"), "--log",
                str(run.out / "log.mcap"))
    assert "error" not in res, res["error"]
    assert res["problems"] == [] and res["console_problems"] == [], res
    info = subprocess.run([*SWARM, "log", "info", str(run.out / "log.mcap")],
                          capture_output=True, text=True, check=False)
    assert info.returncode == 0, info.stderr
    for i in cfg.robot_ids:
        odom = r.pose_topic_of(i)
        assert any(line.split()[:3] == [odom, f"{log.counts[odom]:,}", r.pose.ros_type]
                   for line in info.stdout.splitlines()), info.stdout
    done = subprocess.run([*SWARM, "log", "export", str(run.out / "log.mcap"), "--ros2",
                           str(tmp_path / "bag")], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    copied: dict[str, list[bytes]] = {}
    with Reader(tmp_path / "bag") as reader:
        for conn, _, raw in reader.messages():
            copied.setdefault(conn.topic, []).append(bytes(raw))
            TYPESTORE.deserialize_cdr(raw, conn.msgtype)
    for i in cfg.robot_ids:
        for topic in (r.pose_topic_of(i), r.cmd_topic_of(i)):
            assert copied[topic] == [m.data for m in log.messages if m.topic == topic]
        assert f"/robot{i}/sensed_pose" in copied and f"/robot{i}/pose" in copied
