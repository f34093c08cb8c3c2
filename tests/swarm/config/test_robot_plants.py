"""Each robot's plant (``[[robots]] plant``, default ``[plant] kind``): which robots are real,
and what the config then requires, one line per problem."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import pytest

from swarm.config.model import ConfigError, parse_config
from swarm.config.ros2 import PlantKind

MIXED = Path(__file__).resolve().parents[3] / "configs" / "turtlebots_plus_virtual.toml"


def _doc(**tables: dict[str, Any]) -> dict[str, Any]:
    """The shipped config's TOML, tables merged in."""
    return {**(doc := tomllib.loads(MIXED.read_text(encoding="utf-8"))),
            **{name: {**doc.get(name, {}), **table} for name, table in tables.items()}}


def _problems(doc: dict[str, Any]) -> list[str]:
    with pytest.raises(ConfigError) as err:
        parse_config(doc)
    return err.value.problems


def test_a_robots_own_plant_overrides_the_default() -> None:
    cfg = parse_config(_doc())
    assert cfg.robot_ids_on(PlantKind.ROS2) == [1, 2, 3]
    assert cfg.robot_ids_on(PlantKind.SIM) == list(range(4, 13))
    flipped = _doc(plant={"kind": "ros2"})
    for rc in flipped["robots"][3:]:
        rc["plant"] = "sim"
    cfg = parse_config(flipped)
    assert cfg.robot_ids_on(PlantKind.ROS2) == [1, 2, 3]
    doc = _doc()
    for rc in doc["robots"]:
        rc.pop("plant", None)
    assert parse_config(doc).robot_ids_on(PlantKind.ROS2) == []  # [plant] kind = "sim"


def test_one_real_robot_makes_the_run_realtime_at_the_wall_clock() -> None:
    (line,) = _problems(_doc(run={"mode": "lockstep"}))
    assert line.startswith('robots[0].plant: "ros2" drives robots at the wall clock')
    (line,) = _problems(_doc(realtime={"time_scale": 2.0}))
    assert line.startswith("realtime.time_scale: 2:") and 'robots[0].plant = "ros2"' in line


def test_only_the_real_robots_need_topics_of_their_own() -> None:
    doc = _doc(ros2={"pose_topic": "/mocap/pose"})
    (line,) = _problems(doc)
    assert line.startswith("ros2.pose_topic: robots share a topic")
    for rc in doc["robots"][1:]:
        rc.pop("plant", None)  # one real robot: its topic is its own
    assert parse_config(doc).ros2.pose_topic_of(1) == "/mocap/pose"


def test_realism_acts_on_the_virtual_robots_and_is_refused_without_any() -> None:
    cfg = parse_config(_doc(realism={"pose_sigma": 1.0, "wheel_lag": 0.05}))
    assert cfg.realism.plant
    doc = _doc(realism={"pose_sigma": 1.0})
    for rc in doc["robots"]:
        rc["plant"] = "ros2"
    (line,) = _problems(doc)
    assert line.startswith("realism: the sensing and actuation terms model the simulated plant")


def test_a_bad_plant_names_the_robot() -> None:
    doc = _doc()
    doc["robots"][4]["plant"] = "gazebo"
    (line,) = _problems(doc)
    assert line.startswith("robots[4].plant: Input should be 'sim' or 'ros2'")
