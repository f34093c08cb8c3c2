"""The robots' graph from rmw_zenoh's liveliness tokens: parsed as rmw_zenoh writes them (and as
zenoh-ros2-sdk parses them), alive until gone from every router, and each robot judged ready
or not with one line naming what is there instead."""

from __future__ import annotations

from pathlib import Path

from zenoh_ros2_sdk.discovery import _parse_liveliness_keyexpr

from bus.ros2.graph import Graph
from bus.ros2.messages import type_hash
from bus.ros2.preflight import driver_line, drivers, problem_line, readiness
from bus.ros2.wire import QOS_RELIABLE, endpoint_token, node_token, parse_token, qos_text
from swarm.config.model import load_config
from swarm.config.ros2 import CmdType

TURTLEBOTS = Path(__file__).resolve().parents[3] / "configs" / "turtlebots.toml"
STAMPED = "geometry_msgs/msg/TwistStamped"
KEEP_LAST_10 = "::,10:,:,:,,"  # rclcpp::QoS(KeepLast(10)) as rmw_zenoh writes it


def _turtlebot(robot: int, cmd_type: str = STAMPED, zid: str = "aa01") -> list[str]:
    ns = f"/robot{robot}"
    return [node_token(0, zid, 0, ns, "turtlebot3_node"),
            endpoint_token("MS", 0, zid, 0, 1, ns, "turtlebot3_node", f"{ns}/cmd_vel", cmd_type,
                           KEEP_LAST_10),
            endpoint_token("MP", 0, zid, 0, 2, ns, "turtlebot3_node", f"{ns}/odom",
                           "nav_msgs/msg/Odometry", KEEP_LAST_10)]


def test_tokens_parse_as_the_sdk_reads_them() -> None:
    nn, ms, _ = _turtlebot(1)
    node = parse_token(nn)
    assert node is not None and node.kind == "NN" and node.node_name == "/robot1/turtlebot3_node"
    sub = parse_token(ms)
    assert sub is not None
    assert (sub.kind, sub.topic, sub.ros_type, sub.type_hash) == (
        "MS", "/robot1/cmd_vel", STAMPED, type_hash(STAMPED))
    sdk = _parse_liveliness_keyexpr(ms)
    assert sdk is not None and (sdk["qualified_name"], sdk["type_hash"]) == (
        sub.topic, sub.type_hash)
    assert parse_token("@ros2_lv/0/zid/0/0/XX/%/%/n") is None
    assert parse_token("swarm/run/alive/agent/1") is None


def test_qos_in_words_with_defaults_said_as_such() -> None:
    assert qos_text(QOS_RELIABLE) == "reliable, volatile, keep_last 10"
    assert qos_text(KEEP_LAST_10) == ("reliability default, durability default, keep_last 10")


def test_a_token_on_two_routers_lives_until_gone_from_both() -> None:
    g = Graph(clock=lambda: 0.0)
    key = _turtlebot(1)[1]
    g.on_token(key, True, router=0)
    g.on_token(key, True, router=1)
    g.on_token(key, False, router=0)
    assert [e.token for e in g.entities()] == [key]
    g.on_token(key, False, router=1)
    assert g.entities() == []
    assert [c.alive for c in g.take_changes()] == [True, False]
    g.on_token(key, False, router=1)  # a goodbye of a token not seen: nothing kept, no change
    assert g.routers_of(parse_token(key)) == set() and g._where == {}  # type: ignore[arg-type]
    assert g.take_changes() == []


def test_readiness_names_what_is_there_instead() -> None:
    cfg = load_config(TURTLEBOTS)
    r = cfg.ros2.model_copy(update={"cmd_type": CmdType.TWIST})
    g = Graph(clock=lambda: 0.0)
    for key in _turtlebot(1):
        g.on_token(key, True)
    x = readiness(r, 1, g.entities(), posed=True)
    assert not x.ready
    assert problem_line(r, x, g.entities()) == (
        "robot 1: /robot1/cmd_vel is subscribed as geometry_msgs/msg/TwistStamped by "
        "/robot1/turtlebot3_node; the config sends geometry_msgs/msg/Twist — set [ros2] "
        "cmd_type (nodes seen: /robot1/turtlebot3_node)")
    auto = readiness(cfg.ros2, 1, g.entities(), posed=True)
    assert auto.ready and auto.cmd_type == STAMPED and auto.cmd_by == ("/robot1/turtlebot3_node",)
    # A subscriber of the right name but another hash (another distro's definition).
    other = _turtlebot(2)[1].replace(type_hash(STAMPED), "RIHS01_" + "0" * 64)
    g.on_token(other, True)
    x2 = readiness(cfg.ros2, 2, g.entities(), posed=True)
    assert x2.problems[0].startswith("/robot2/cmd_vel is subscribed as "
                                     "geometry_msgs/msg/TwistStamped (type hash RIHS01_000")


def test_auto_refuses_a_cmd_topic_of_neither_type() -> None:
    cfg = load_config(TURTLEBOTS)
    g = Graph(clock=lambda: 0.0)
    for key in _turtlebot(1, cmd_type="geometry_msgs/msg/Accel"):
        g.on_token(key, True)
    x = readiness(cfg.ros2, 1, g.entities(), posed=True)
    assert x.cmd_type is None and x.problems == (
        "/robot1/cmd_vel is subscribed as geometry_msgs/msg/Accel by /robot1/turtlebot3_node; "
        "cmd_type \"auto\" sends only geometry_msgs/msg/Twist or TwistStamped — set [ros2] "
        "cmd_topic to a topic that takes one",)


def test_drivers_are_the_other_sessions_publishers_of_the_type_the_robot_takes() -> None:
    """What reaches robot 1's cmd_vel from elsewhere: a teleop and another run's bridge (the
    same node name as ours, another session), not our own publisher, not one of the type the
    robot does not take, not another robot's topic."""
    r = load_config(TURTLEBOTS).ros2
    pub = [("dd04", "/", "teleop_twist_keyboard", "/robot1/cmd_vel", STAMPED),
           ("ff06", "/", "swarm_bridge", "/robot1/cmd_vel", STAMPED),
           ("bb01", "/", "swarm_bridge", "/robot1/cmd_vel", STAMPED),  # this run's
           ("ee05", "/", "teleop_twist_keyboard", "/robot1/cmd_vel", "geometry_msgs/msg/Twist"),
           ("dd04", "/", "teleop_twist_keyboard", "/robot2/cmd_vel", STAMPED)]
    entities = [e for z, ns, node, topic, t in pub
                if (e := parse_token(endpoint_token("MP", 0, z, 0, 1, ns, node, topic, t,
                                                    KEEP_LAST_10))) is not None]
    found = drivers(r, 1, entities, STAMPED, ours={"bb01"})
    assert found == {"/teleop_twist_keyboard (session dd04)", "/swarm_bridge (session ff06)"}
    assert driver_line(r, 1, found) == (
        "robot 1: /robot1/cmd_vel is already published on by /swarm_bridge (session ff06), "
        "/teleop_twist_keyboard (session dd04): another run or a teleop drives it; stop it, or "
        "set [ros2] shared = true if sharing the robots is intended")
    assert drivers(r, 3, entities, STAMPED) == set()
