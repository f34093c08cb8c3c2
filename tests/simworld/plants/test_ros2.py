"""The ROS 2 plant's per-tick logic, on a real Role over the loopback bus and a stand-in for
the robots' node (CDR messages from rosbags' Jazzy typestore, graph tokens as a Jazzy
TurtleBot's rmw_zenoh declares them), with a clock the test moves: poses become states
through the frame map, commands become TwistStamped by eq. (2) (``cmd_type = "auto"``), and
the plant sends zero velocity on a stale pose, after a pose jump (for good), while a robot's
subscription is gone, and at its close; it refuses to start with a robot not ready."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from bus.role import Role
from bus.ros2.messages import decode, encode
from bus.ros2.wire import endpoint_token, node_token
from bus.testing import LoopbackBus
from simworld.plants.real_robot import Hold
from simworld.plants.ros2 import Ros2Plant
from swarm.config.model import Config, load_config
from swarm.config.ros2 import OnForeign
from swarm.wire.codec import decode as decode_msg
from swarm.wire.keys import Keys
from swarm.wire.messages import Event, EventKind

TURTLEBOTS = Path(__file__).resolve().parents[3] / "configs" / "turtlebots.toml"
JAZZY = get_typestore(Stores.ROS2_JAZZY)
ODOM = "nav_msgs/msg/Odometry"
STAMPED = "geometry_msgs/msg/TwistStamped"


def _held(plant: Ros2Plant, why: Hold) -> set[int]:
    """The robots the plant holds for ``why`` now."""
    return {i for i, r in plant.robots.items() if r.held is why}


class _Publisher:
    def __init__(self, sent: list[tuple[str, float, float]], topic: str, ros_type: str) -> None:
        self.sent, self.topic, self.ros_type = sent, topic, ros_type

    def put(self, msg: Any) -> None:
        back = decode(encode(msg, self.ros_type), self.ros_type)  # what goes on the wire
        t = getattr(back, "twist", back)
        self.sent.append((self.topic, t.linear.x, t.angular.z))


class _Node:
    """What the plant uses of :class:`bus.ros2.node.Ros2Node`: subscribe, publisher, watch_graph,
    close."""

    def __init__(self) -> None:
        self.subs: dict[str, Callable[[Any], None]] = {}
        self.sent: list[tuple[str, float, float]] = []
        self.closed = False
        self.malformed = 0
        self.on_token: Callable[..., None] | None = None
        self.zids = ["bb01"]

    def watch_graph(self, on_token: Callable[..., None]) -> None:
        self.on_token = on_token

    def turtlebot(self, robot: int, alive: bool = True, cmd_type: str = STAMPED,
                  zid: str = "aa01") -> None:
        """A Jazzy turtlebot3_node's tokens (its QoS as rmw_zenoh writes KeepLast(10))."""
        assert self.on_token is not None
        ns = f"/robot{robot}"
        for key in (node_token(0, zid, 0, ns, "turtlebot3_node"),
                    endpoint_token("MS", 0, zid, 0, 1, ns, "turtlebot3_node", f"{ns}/cmd_vel",
                                   cmd_type, "::,10:,:,:,,"),
                    endpoint_token("MP", 0, zid, 0, 2, ns, "turtlebot3_node", f"{ns}/odom",
                                   ODOM, "::,10:,:,:,,")):
            self.on_token(key, alive, router=0)

    def teleop(self, robot: int, alive: bool = True, zid: str = "cc01",
               node: str = "teleop_twist_keyboard") -> None:
        """Another node's publisher on the robot's cmd_vel (a person's teleop)."""
        assert self.on_token is not None
        self.on_token(endpoint_token("MP", 0, zid, 0, 1, "/", node, f"/robot{robot}/cmd_vel",
                                     STAMPED, "::,10:,:,:,,"), alive, router=0)

    def subscribe(self, topic: str, ros_type: str, on_message: Callable[[Any], None]) -> None:
        assert ros_type == ODOM
        self.subs[topic] = on_message

    def publisher(self, topic: str, ros_type: str, via: int = 0) -> _Publisher:
        assert via == 0
        return _Publisher(self.sent, topic, ros_type)

    def close(self) -> None:
        self.closed = True

    def odom(self, robot: int, x: float, y: float, yaw: float) -> None:
        t = JAZZY.types
        pose = t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
            orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2),
                                                          w=math.cos(yaw / 2)))
        zero = t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
        msg = t[ODOM](
            header=t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](
                sec=0, nanosec=0), frame_id="odom"),
            child_frame_id="base_footprint",
            pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
            twist=t["geometry_msgs/msg/TwistWithCovariance"](
                twist=t["geometry_msgs/msg/Twist"](linear=zero, angular=zero),
                covariance=np.zeros(36)))
        self.subs[f"/robot{robot}/odom"](decode(encode(msg, ODOM), ODOM))

    def last(self, robot: int) -> tuple[float, float]:
        _, v, w = next(s for s in reversed(self.sent) if s[0] == f"/robot{robot}/cmd_vel")
        return v, w


class _Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


@dataclass
class Rig:
    plant: Ros2Plant
    node: _Node
    clock: _Clock
    cfg: Config
    bus: LoopbackBus

    def events(self, kind: EventKind) -> list[Event]:
        """The world's events of one kind, as published on its event key."""
        key = Keys("t").event("world", 0)
        out = [decode_msg(Event, p, k) for k, p in self.bus.puts if k == key]
        return [e for e in out if e.kind is kind]


@pytest.fixture
def rig() -> Rig:
    return _rig(load_config(TURTLEBOTS))


def _ros2(**update: Any) -> Config:
    """The TurtleBot config with these ``[ros2]`` keys."""
    cfg = load_config(TURTLEBOTS)
    return cfg.model_copy(update={"ros2": cfg.ros2.model_copy(update=update)})


def _rig(cfg: Config) -> Rig:
    node, clock, bus = _Node(), _Clock(), LoopbackBus()
    role = Role("world", 0, cfg, Keys("t"), bus.link("world"))
    plant = Ros2Plant(role, node, clock=clock)  # type: ignore[arg-type]
    for i in cfg.robot_ids:
        node.turtlebot(i)
        node.odom(i, 0.0, 0.0, 0.0)  # each odometry begins at its start (frame = "start")
    assert plant.preflight(0.0, lambda: False) == []
    plant.start(guard=False)
    return Rig(plant, node, clock, cfg, bus)


def test_odometry_at_start_is_the_start_and_wheels_drive_by_eq_2(rig: Rig) -> None:
    plant, node, clock, cfg = rig.plant, rig.node, rig.clock, rig.cfg
    np.testing.assert_allclose(plant.poses(), [rc.start for rc in cfg.robots], atol=1e-12)
    clock.now += 0.5
    node.odom(1, 0.1, 0.0, 0.0)  # 10 cm straight ahead: robot 1 faces +y at (0, 125)
    node.odom(2, 0.0, 0.0, 0.0)
    node.odom(3, 0.0, 0.0, 0.0)
    np.testing.assert_allclose(plant.poses()[0], [0.0, 135.0, 0.0], atol=1e-9)
    plant.step(np.array([[2.0, -2.0], [1.0, 1.0], [0.0, 0.0]]))
    r, L = cfg.robot.wheel_radius, cfg.robot.axle_length
    assert node.last(1) == pytest.approx((0.01 * r * 2.0, 0.0))
    assert node.last(2) == pytest.approx((0.0, -r / L * 2.0))


def test_stale_pose_stops_the_robot_until_a_fresh_one(rig: Rig) -> None:
    plant, node, clock, cfg = rig.plant, rig.node, rig.clock, rig.cfg
    go = np.full((3, 2), [2.0, -2.0])
    plant.poses()
    clock.now += cfg.realtime.cmd_timeout + 0.01
    node.odom(1, 0.0, 0.0, 0.0)
    node.odom(2, 0.0, 0.0, 0.0)  # robot 3 says nothing
    plant.poses()
    plant.step(go)
    assert _held(plant, Hold.STALE) == {3}
    assert node.last(3) == (0.0, 0.0) and node.last(1)[0] > 0
    assert [e.peer for e in rig.events(EventKind.STALE_POSE)] == [3]
    node.odom(3, 0.0, 0.0, 0.0)
    plant.poses()
    plant.step(go)
    assert node.last(3)[0] > 0


def test_pose_jump_stops_the_robot_for_the_rest_of_the_run(rig: Rig) -> None:
    plant, node, clock = rig.plant, rig.node, rig.clock
    go = np.full((3, 2), [2.0, -2.0])
    plant.poses()
    clock.now += 0.02
    node.odom(2, 0.5, 0.0, 0.0)  # 50 cm in 20 ms: a mocap swap, not a Burger
    node.odom(1, 0.004, 0.0, 0.0)  # 4 mm in 20 ms: what its wheels allow
    before = plant.poses()[1].copy()
    plant.step(go)
    assert _held(plant, Hold.JUMPED) == {2}
    assert node.last(2) == (0.0, 0.0) and node.last(1)[0] > 0
    (jump,) = rig.events(EventKind.POSE_JUMP)
    assert jump.peer == 2 and jump.detail.startswith("moved 50 cm")
    np.testing.assert_allclose(before, [125.0, 125.0, 0.0], atol=1e-9)  # its last plausible
    clock.now += 0.02
    node.odom(2, 0.0, 0.0, 0.0)  # back where it was: still stopped
    plant.poses()
    plant.step(go)
    assert node.last(2) == (0.0, 0.0)


def test_close_sends_every_robot_zero(rig: Rig) -> None:
    plant, node, cfg = rig.plant, rig.node, rig.cfg
    plant.poses()
    plant.step(np.full((3, 2), [2.0, -2.0]))
    plant.close()
    assert all(node.last(i) == (0.0, 0.0) for i in cfg.robot_ids) and node.closed


def test_the_log_names_the_plant_and_counts_malformed_poses(rig: Rig) -> None:
    plant, node, cfg = rig.plant, rig.node, rig.cfg
    node.malformed = 2  # what Ros2Node counts when a pose payload is not its CDR
    plant.poses()
    plants = rig.events(EventKind.PLANT)
    assert [e.peer for e in plants] == cfg.robot_ids
    assert plants[0].detail.startswith("ros2 router tcp/127.0.0.1:7447 domain 0: pose "
                                       "/robot1/odom (nav_msgs/msg/Odometry), cmd /robot1/cmd_vel")
    (bad,) = rig.events(EventKind.MALFORMED)
    assert bad.detail.startswith("2 payloads")


def test_a_robot_not_ready_is_named_and_nothing_is_sent() -> None:
    cfg = load_config(TURTLEBOTS)
    node, clock, bus = _Node(), _Clock(), LoopbackBus()
    role = Role("world", 0, cfg, Keys("t"), bus.link("world"))
    plant = Ros2Plant(role, node, clock=clock)  # type: ignore[arg-type]
    node.turtlebot(1)
    node.turtlebot(2, cmd_type="geometry_msgs/msg/Twist")
    node.turtlebot(3, cmd_type="geometry_msgs/msg/Twist")
    node.turtlebot(3, zid="bb02")  # robot 3: two nodes, one of each type
    for i in (1, 2):
        node.odom(i, 0.0, 0.0, 0.0)
    lines = plant.preflight(0.0, lambda: False)
    assert lines == [
        "robot 3: /robot3/cmd_vel is subscribed as geometry_msgs/msg/Twist by "
        "/robot3/turtlebot3_node; geometry_msgs/msg/TwistStamped by /robot3/turtlebot3_node: "
        "both types; set [ros2] cmd_type to the one its base acts on; /robot3/odom is "
        "published by /robot3/turtlebot3_node but no pose of it arrived (nodes seen: "
        "/robot3/turtlebot3_node)"]
    plant.step(np.ones((3, 2)))
    plant.close()
    assert node.sent == []  # no publisher before the start: nothing ever sent


def test_a_vanished_subscription_stops_its_robot_until_it_returns(rig: Rig) -> None:
    plant, node, clock = rig.plant, rig.node, rig.clock
    go = np.full((3, 2), [2.0, -2.0])
    plant.poses()
    plant.step(go)
    node.turtlebot(2, alive=False)  # its node died
    plant.poses()
    plant.step(go)
    assert _held(plant, Hold.GONE) == {2} and node.last(2) == (0.0, 0.0) and node.last(1)[0] > 0
    node.turtlebot(2)  # the same session back (a healed link): driven again
    clock.now += 0.02
    for i in (1, 2, 3):
        node.odom(i, 0.0, 0.0, 0.0)
    plant.poses()
    plant.step(go)
    assert not _held(plant, Hold.GONE) and node.last(2)[0] > 0
    node.turtlebot(2, alive=False)
    plant.poses()
    node.turtlebot(2, zid="cc03")  # a new node: its odometry restarted from zero
    plant.poses()
    plant.step(go)
    assert _held(plant, Hold.RESTARTED) == {2} and node.last(2) == (0.0, 0.0)
    details = [e.detail for e in rig.events(EventKind.ROS2_GRAPH)]
    assert details[0].startswith("/robot2/cmd_vel has no subscriber of "
                                 "geometry_msgs/msg/TwistStamped; /robot2/odom has no publisher")
    assert details[1].startswith("back: ") and "new session" in details[3]
    assert {i: r.driven for i, r in plant.robots.items()} == {1: 4, 2: 2, 3: 4}


def test_other_nodes_on_a_robots_topics_coming_and_going_leave_it_driven(rig: Rig) -> None:
    """A teleop node publishing on cmd_vel and RViz subscribing to odom are not the robot: their
    leaving is no graph change of the robot's."""
    plant, node = rig.plant, rig.node
    go = np.full((3, 2), [2.0, -2.0])
    others = [endpoint_token("MP", 0, "dd04", 0, 1, "/", "teleop_twist_keyboard",
                             "/robot2/cmd_vel", "geometry_msgs/msg/TwistStamped", "::,10:,:,:,,"),
              endpoint_token("MS", 0, "ee05", 0, 1, "/", "rviz2", "/robot2/odom", ODOM,
                             "::,10:,:,:,,")]
    assert node.on_token is not None
    for alive in (True, False):
        for key in others:
            node.on_token(key, alive, router=0)
        plant.poses()
        plant.step(go)
    assert not _held(plant, Hold.GONE) and node.last(2)[0] > 0
    assert not rig.events(EventKind.ROS2_GRAPH)


def test_driven_is_reported_at_the_last_tick_and_undriven_robots_named(rig: Rig) -> None:
    plant, node, cfg = rig.plant, rig.node, rig.cfg
    plant.poses()
    plant.step(np.ones((3, 2)))
    node.turtlebot(3, alive=False)
    plant.poses()
    while plant.tick < cfg.steps:
        plant.step(np.ones((3, 2)))
    driven = {e.peer: e.detail for e in rig.events(EventKind.DRIVEN)}
    assert driven[1] == f"driven {cfg.steps * cfg.run.dt:.2f} s of {cfg.run.duration:g} s"
    assert driven[3].startswith("driven 0.05 s of 60 s; gone since t = 0.05 s")
    assert plant.undriven() == ["robot 3: /robot3/cmd_vel has no subscriber of "
                                "geometry_msgs/msg/TwistStamped; /robot3/odom has no publisher "
                                "since t = 0.05 s: driven 0.05 s, then lost"]


def test_a_robot_already_driven_by_another_node_is_refused_unless_shared() -> None:
    """Before the start: a publisher not of this run on a robot's cmd_vel (another swarm's
    bridge, of the same name) is one line naming it; with ``shared`` none."""
    for shared in (False, True):
        cfg = _ros2(shared=shared)
        node, bus = _Node(), LoopbackBus()
        role = Role("world", 0, cfg, Keys("t"), bus.link("world"))
        plant = Ros2Plant(role, node, clock=_Clock())  # type: ignore[arg-type]
        for i in cfg.robot_ids:
            node.turtlebot(i)
            node.odom(i, 0.0, 0.0, 0.0)
        node.teleop(2, zid="ff06", node="swarm_bridge")
        lines = plant.preflight(0.0, lambda: False)
        assert lines == ([] if shared else [
            "robot 2: /robot2/cmd_vel is already published on by /swarm_bridge (session "
            "ff06): another run or a teleop drives it; stop it, or set [ros2] shared = true "
            "if sharing the robots is intended"])


def test_a_teleop_takes_a_robot_over_until_it_goes(rig: Rig) -> None:
    """During the run: a foreign publisher is an event naming it; the robot is sent nothing
    (not even zeros) while it is there and driven again when it goes; the driven event says
    who else drove it and when."""
    plant, node, cfg = rig.plant, rig.node, rig.cfg
    go = np.full((3, 2), [2.0, -2.0])
    plant.poses()
    plant.step(go)
    node.teleop(2)
    plant.poses()
    sent = len(node.sent)
    plant.step(go)
    assert [topic for topic, _, _ in node.sent[sent:]] == ["/robot1/cmd_vel", "/robot3/cmd_vel"]
    assert _held(plant, Hold.TAKEN_OVER) == {2}
    plant.close()  # not even the end's zero goes to a robot a person drives
    assert "/robot2/cmd_vel" not in [topic for topic, _, _ in node.sent[sent:]]
    plant._closed = False  # the same plant, on: the teleop leaves
    node.teleop(2, alive=False)
    plant.poses()
    plant.step(go)
    assert node.last(2)[0] > 0 and not _held(plant, Hold.TAKEN_OVER)
    came, went = rig.events(EventKind.FOREIGN_DRIVER)
    assert came.peer == went.peer == 2
    assert came.detail == ("/teleop_twist_keyboard (session cc01) publishes on /robot2/cmd_vel: "
                           "the swarm sends it nothing until it goes")
    assert went.detail.startswith("/teleop_twist_keyboard (session cc01) no longer publishes")
    while plant.tick < cfg.steps:
        plant.step(go)
    driven = {e.peer: e.detail for e in rig.events(EventKind.DRIVEN)}
    assert driven[2].endswith("; also driven by /teleop_twist_keyboard (session cc01) from "
                              "t = 0.05 s to 0.10 s")
    assert "also driven" not in driven[1]


def test_on_foreign_stop_stops_the_run_and_shared_only_reports() -> None:
    stop = _rig(_ros2(on_foreign=OnForeign.STOP))
    stop.plant.poses()
    stop.node.teleop(1)
    stop.plant.poses()
    assert stop.plant.role.stopping.is_set()
    (account, *_) = stop.events(EventKind.DRIVEN)  # said at once: the run ends
    assert account.detail.endswith("also driven by /teleop_twist_keyboard (session cc01) "
                                   "from t = 0.00 s")
    assert stop.plant.halted == ('robot 1: /robot1/cmd_vel is published on by '
                                 '/teleop_twist_keyboard (session cc01) (on_foreign = "stop")')
    shared = _rig(_ros2(shared=True))
    shared.plant.poses()
    shared.node.teleop(1)
    shared.plant.poses()
    shared.plant.step(np.full((3, 2), [2.0, -2.0]))
    assert shared.node.last(1)[0] > 0 and not shared.plant.role.stopping.is_set()
    (note,) = shared.events(EventKind.FOREIGN_DRIVER)
    assert note.detail.endswith("sharing intended ([ros2] shared): still driven")
