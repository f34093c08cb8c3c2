"""The [plant] and [ros2] tables: defaults, derived topics, and one line per problem."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import pytest

from swarm.config.model import ConfigError, parse_config
from swarm.config.ros2 import CmdType, PlantKind, PoseSource

TURTLEBOTS = Path(__file__).resolve().parents[3] / "configs" / "turtlebots.toml"


def _doc(**tables: dict[str, Any]) -> dict[str, Any]:
    doc = tomllib.loads(TURTLEBOTS.read_text(encoding="utf-8"))
    for name, table in tables.items():
        doc.setdefault(name, {}).update(table)
    return doc


def _problems(**tables: dict[str, Any]) -> list[str]:
    with pytest.raises(ConfigError) as err:
        parse_config(_doc(**tables))
    return err.value.problems


def test_shipped_config_drives_ros2_robots_in_metres() -> None:
    cfg = parse_config(_doc())
    assert cfg.plant.kind is PlantKind.ROS2
    r = cfg.ros2
    assert r.connect == ["tcp/127.0.0.1:7447"] and r.domain_id == 0
    assert r.pose is PoseSource.ODOM and r.cmd_type is CmdType.AUTO
    assert r.metres_per_unit == 0.01 and r.pose_frame == "start"
    assert [r.pose_topic_of(i) for i in cfg.robot_ids] == ["/robot1/odom", "/robot2/odom",
                                                           "/robot3/odom"]
    assert r.cmd_topic_of(2) == "/robot2/cmd_vel"


def test_the_default_plant_is_the_simulation() -> None:
    doc = _doc()
    del doc["plant"], doc["ros2"]
    assert parse_config(doc).plant.kind is PlantKind.SIM


def test_topics_relative_to_the_namespace_or_absolute() -> None:
    doc = _doc(ros2={"namespace": "tb{id}", "pose": "pose",
                     "pose_topic": "/vrpn_mocap/burger{id}/pose", "cmd_topic": "base/cmd_vel"})
    del doc["ros2"]["frame"]
    r = parse_config(doc).ros2
    assert r.pose_topic_of(3) == "/vrpn_mocap/burger3/pose"
    assert r.cmd_topic_of(3) == "/tb3/base/cmd_vel"
    assert r.pose.ros_type == "geometry_msgs/msg/PoseStamped"
    assert r.pose_frame == "shared"


def test_lockstep_with_ros2_is_one_clear_error() -> None:
    (line,) = _problems(run={"mode": "lockstep"})
    assert line.startswith("plant.kind:") and "realtime" in line and "lockstep" in line


def test_ros2_runs_at_the_wall_clock() -> None:
    (line,) = _problems(realtime={"time_scale": 2.0})
    assert line.startswith("realtime.time_scale: 2:")


@pytest.mark.parametrize(("table", "expect"), [
    ({"cmd_topic": "/robot{id}/2cmd"}, "ros2.cmd_topic: '/robot{id}/2cmd' is not a ROS 2 name"),
    ({"namespace": "/robot{name}"}, "ros2.namespace: '/robot{name}': only {id}"),
    ({"pose_topic": "/mocap/pose"}, "ros2.pose_topic: robots share a topic (/mocap/pose)"),
    ({"cmd_typ": "geometry_msgs/msg/Twist"}, "ros2.cmd_typ: unknown key (did you mean cmd_type?)"),
    ({"cmd_type": "geometry_msgs/msg/Twist2"}, "ros2.cmd_type: Input should be"),
    ({"domain_id": 300}, "ros2.domain_id: Input should be less than or equal to 232"),
    ({"pose": "gps"}, "ros2.pose: Input should be 'odom' or 'pose'"),
    ({"connect": []}, "ros2.connect: List should have at least 1 item"),
])
def test_ros2_table_problems_name_the_field(table: dict[str, Any], expect: str) -> None:
    (line,) = _problems(ros2=table)
    assert line.startswith(expect), line
