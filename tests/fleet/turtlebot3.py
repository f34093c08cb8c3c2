"""One TurtleBot 3 Burger on ROS 2 Jazzy with rmw_zenoh, as its sources make it (the stand-in).

``python -m tests.fleet.turtlebot3 --id N --router ENDPOINT`` is the robot's computer: the
motors (a unicycle at 100 Hz whose speeds follow their command with a first-order lag) and
``turtlebot3_node`` as rmw_zenoh runs it. It imports nothing of the project: it runs on the
Zenoh the robots' side has (Jazzy's rmw_zenoh 0.2.9 vendors Zenoh 1.6.2), and its rmw_zenoh
is written here from rmw_zenoh's ``docs/design.md`` and ``liveliness_utils.cpp``, not from the
bridge's :mod:`bus.ros2.wire`, so the two can disagree.

From ROBOTIS-GIT/turtlebot3 (branch jazzy, ``turtlebot3_node`` 2.3.x):

- ``param/burger.yaml`` ``enable_stamped_cmd_vel: true``: ``cmd_vel`` is subscribed as
  ``geometry_msgs/msg/TwistStamped`` (``--unstamped``: ``Twist``, as Humble's file says), with
  ``rclcpp::QoS(rclcpp::KeepLast(10))`` (reliable, volatile);
- the callback writes ``int32(linear.x * 100)`` and ``int32(angular.z * 100)`` to the OpenCR
  control table: commands are truncated toward zero to 0.01 m/s and 0.01 rad/s (and the
  firmware holds them at the Burger's 0.22 m/s and 2.84 rad/s); the node has no command
  timeout: the last command holds;
- ``odom`` (``nav_msgs/msg/Odometry``, KeepLast(10)) from a 50 ms timer, from (0, 0, 0) where
  the node started, frame ids ``<ns>/odom`` and ``<ns>/base_footprint`` (namespace without its
  leading ``/``).

From rmw_zenoh (what a Jazzy robot puts on the wire):

- the node's session is a Zenoh *peer* connecting to the router given (``tcp/localhost:7447``,
  its own ``rmw_zenohd``, by default), listening on ``tcp/127.0.0.1:0``, multicast off;
- liveliness tokens ``@ros2_lv/<domain>/<zid>/<nid>/<id>/<NN|MP|MS>/<enclave>/<ns>/<name>
  [/<topic>/<type>/<hash>/<qos>]``, ``/`` in a name written ``%``, the QoS with only its
  non-default fields written (the defaults of rmw_zenoh's ``qos.cpp``: reliable, volatile,
  keep last 42, infinite durations, automatic liveliness);
- a publication's attachment: ``i64 sequence | i64 source timestamp ns | 16 | 16-byte GID``
  (33 bytes, rmw_zenoh_cpp >= 0.2.4), the GID the XXH3-128 of the publisher's token (low,
  then high 64 bits). A sample without such an attachment is dropped (rmw_zenoh cannot take
  it); the robot also counts commands whose GID is no publisher in its graph and sequence
  numbers that do not increase (per GID), and samples under the topic's name with another type or
  hash (which rmw_zenoh never delivers).

Lines on stdin: ``stop`` (no more poses), ``drop S`` (none for S seconds, then back: its end
printed too), ``jump DX`` (poses shifted by DX m along x),
``zero`` (answered when the next zero command arrives), ``die`` (the node's session closes:
its tokens vanish, the motors hold their last command), ``revive`` (the node starts again:
new session, odometry from zero). Each is answered on stdout with the monotonic time it took
effect. SIGTERM or SIGINT: the report (commands, lab poses, wire checks) goes to ``--report``.
"""

from __future__ import annotations

import argparse
import cmath
import json
import math
import signal
import struct
import sys
import threading
import time
from collections.abc import Sequence
from importlib.metadata import version
from pathlib import Path
from typing import Any

import numpy as np
import xxhash
import zenoh
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_typestore

JAZZY = get_typestore(Stores.ROS2_JAZZY)
PHYSICS_HZ = 100.0
ODOM_PERIOD = 0.05  # turtlebot3_node's odometry timer, 50 ms
MOCAP_PERIOD = 0.01  # a motion-capture driver's stream: its system's frame rate (100-360 Hz)
TRACE_PERIOD = 0.1  # how often the lab pose is kept for the report (s)
LINEAR_MAX, ANGULAR_MAX = 0.22, 2.84  # Burger: m/s, rad/s
ATTACHMENT = struct.Struct("<qqB16s")
"""rmw_zenoh's publication attachment: sequence, source timestamp, GID length, GID."""
QOS_KEEP_LAST_10 = "::,10:,:,:,,"
"""rclcpp::QoS(KeepLast(10)) as rmw_zenoh writes it: all but the depth are its defaults."""


def _mangle(name: str) -> str:
    return name.replace("/", "%")


def _dds(ros_type: str) -> str:
    pkg, kind, name = ros_type.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def _hash(ros_type: str) -> str:
    return str(JAZZY.hash_rihs01(ros_type))


class Node:
    """turtlebot3_node's ROS 2 side: one rmw_zenoh context (a peer session) on the router."""

    def __init__(self, robot: TurtleBot) -> None:
        self.robot = robot
        a = robot.args
        conf = zenoh.Config()
        conf.insert_json5("mode", '"peer"')
        conf.insert_json5("connect/endpoints", json.dumps([a.router]))
        conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
        conf.insert_json5("scouting/multicast/enabled", "false")
        self.session = zenoh.open(conf)
        self.zid = str(self.session.info.zid())
        self.entities = 0
        self.keep: list[Any] = []
        ns = robot.namespace
        self.prefix = (f"@ros2_lv/{a.domain}/{self.zid}/0/{{id}}/{{kind}}/%/{_mangle(ns)}/"
                       "turtlebot3_node")
        self._token("NN")
        self.cmd_type = ("geometry_msgs/msg/Twist" if a.unstamped
                         else "geometry_msgs/msg/TwistStamped")
        cmd_topic, odom_topic = f"{ns}/cmd_vel", f"{ns}/odom"
        self.cmd_key = self._key(cmd_topic, self.cmd_type)
        # The graph first, so the bridge's publishers are known before its first command.
        self.keep.append(self.session.liveliness().declare_subscriber(
            f"@ros2_lv/{a.domain}/**", robot.on_token, history=True))
        self.keep.append(self.session.declare_subscriber(self.cmd_key, robot.on_cmd))
        self.keep.append(self.session.declare_subscriber(
            f"{a.domain}/{cmd_topic.strip('/')}/**", robot.on_any_cmd_key))
        self._token("MS", cmd_topic, self.cmd_type)
        odom_type = "nav_msgs/msg/Odometry"
        self.odom = self.session.declare_publisher(self._key(odom_topic, odom_type))
        self.odom_gid = self._gid(self._token("MP", odom_topic, odom_type))
        self.odom_seq = 0
        self.mocap = None
        if a.mocap is not None:  # a motion-capture pose of this robot, in the lab's frame
            pose_type = "geometry_msgs/msg/PoseStamped"
            self.mocap = self.session.declare_publisher(self._key(a.mocap, pose_type))
            self.mocap_gid = self._gid(self._token("MP", a.mocap, pose_type))
            self.mocap_seq = 0

    def _key(self, topic: str, ros_type: str) -> str:
        return f"{self.robot.args.domain}/{topic.strip('/')}/{_dds(ros_type)}/{_hash(ros_type)}"

    def _token(self, kind: str, topic: str | None = None, ros_type: str | None = None) -> str:
        eid, self.entities = self.entities, self.entities + 1
        key = self.prefix.format(id=eid, kind=kind)
        if topic is not None and ros_type is not None:
            key += f"/{_mangle(topic)}/{_dds(ros_type)}/{_hash(ros_type)}/{QOS_KEEP_LAST_10}"
        self.keep.append(self.session.liveliness().declare_token(key))
        return key

    @staticmethod
    def _gid(token: str) -> bytes:
        return xxhash.xxh3_128_intdigest(token.encode()).to_bytes(16, "little")

    def publish_odom(self, odom: bytes) -> None:
        self.odom_seq += 1
        self.odom.put(odom, attachment=ATTACHMENT.pack(self.odom_seq, time.time_ns(), 16,
                                                       self.odom_gid))

    def publish_mocap(self, pose: bytes) -> None:
        assert self.mocap is not None
        self.mocap_seq += 1
        self.mocap.put(pose, attachment=ATTACHMENT.pack(self.mocap_seq, time.time_ns(), 16,
                                                        self.mocap_gid))

    def close(self) -> None:
        self.session.close()


class TurtleBot:
    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.namespace = f"/robot{args.id}" if args.namespace is None else args.namespace
        self.frame_prefix = self.namespace.strip("/")
        x, y, yaw = args.start
        self.where, self.yaw = complex(x, y), yaw  # true pose in the lab (m, rad from +x)
        self.lock = threading.Lock()
        self.commanded = threading.Condition(self.lock)
        self.v = self.w = 0.0
        self.cmd = (0.0, 0.0)
        self.commands: list[tuple[float, float, float]] = []
        """(monotonic s, v, ω) of every command taken, as the motors got it."""
        self.trace: list[tuple[float, float, float]] = []
        self.odom_origin = (self.where, self.yaw)
        self.silent = False
        self.shift = 0.0
        self.publishers: dict[bytes, str] = {}
        """GID -> token of every MP token on the cmd topic seen in the graph so far."""
        self.last_seq: dict[bytes, int] = {}
        self.checks = {"dropped_bad_attachment": 0, "unknown_gid": 0, "sequence_not_increasing": 0,
                       "other_type_or_hash": 0}
        self.stopping = threading.Event()
        self.node: Node | None = Node(self)

    # -- Zenoh callbacks: decode and store --------------------------------------------------
    def on_token(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        parts = key.split("/")
        if len(parts) != 13 or parts[5] != "MP" or parts[9] != _mangle(f"{self.namespace}/cmd_vel"):
            return
        if sample.kind == zenoh.SampleKind.PUT:
            # Kept when gone: a publisher's last sample can arrive after its token's
            # undeclaration (declarations travel ahead of data).
            with self.lock:
                self.publishers[Node._gid(key)] = key

    def on_any_cmd_key(self, sample: zenoh.Sample) -> None:
        node = self.node
        if node is not None and str(sample.key_expr) != node.cmd_key:
            with self.lock:
                self.checks["other_type_or_hash"] += 1

    def on_cmd(self, sample: zenoh.Sample) -> None:
        att = sample.attachment
        raw = b"" if att is None else att.to_bytes()
        node = self.node
        if node is None:
            return
        with self.lock:
            if len(raw) != ATTACHMENT.size or raw[16] != 16:
                self.checks["dropped_bad_attachment"] += 1
                return
            seq, _, _, gid = ATTACHMENT.unpack(raw)
            if gid not in self.publishers:
                self.checks["unknown_gid"] += 1
            if seq <= self.last_seq.get(gid, 0):
                self.checks["sequence_not_increasing"] += 1
            self.last_seq[gid] = seq
        try:
            msg = JAZZY.deserialize_cdr(sample.payload.to_bytes(), node.cmd_type)
        except SerdeError:
            return
        t = getattr(msg, "twist", msg)
        # turtlebot3_node: int32(x * 100) into the control table; the firmware's limits.
        v = max(-LINEAR_MAX, min(LINEAR_MAX, math.trunc(t.linear.x * 100) / 100))
        w = max(-ANGULAR_MAX, min(ANGULAR_MAX, math.trunc(t.angular.z * 100) / 100))
        with self.lock:
            self.cmd = (v, w)
            self.commands.append((time.monotonic(), v, w))
            self.commanded.notify_all()

    # -- loops ------------------------------------------------------------------------------
    def physics(self) -> None:
        dt = 1.0 / PHYSICS_HZ
        keep = math.exp(-dt / self.args.lag)
        next_t = next_trace = time.monotonic()
        while not self.stopping.is_set():
            with self.lock:
                self.v = keep * self.v + (1 - keep) * self.cmd[0]
                self.w = keep * self.w + (1 - keep) * self.cmd[1]
                self.where += dt * self.v * cmath.exp(1j * self.yaw)
                self.yaw += dt * self.w
                now = time.monotonic()
                if now >= next_trace:
                    self.trace.append((now, self.where.real, self.where.imag))
                    next_trace += TRACE_PERIOD
            next_t += dt
            time.sleep(max(0.0, next_t - time.monotonic()))

    def odometry(self) -> None:
        next_t = time.monotonic()
        while not self.stopping.is_set():
            with self.lock:
                node = None if self.silent else self.node
                odom = self._odom() if node is not None else b""
            if node is not None:
                node.publish_odom(odom)
            next_t += ODOM_PERIOD
            time.sleep(max(0.0, next_t - time.monotonic()))

    def motion_capture(self) -> None:
        """``--mocap``: the true pose at a motion-capture system's frame rate."""
        next_t = time.monotonic()
        while not self.stopping.is_set():
            with self.lock:
                node = None if self.silent else self.node
                pose = self._mocap() if node is not None else b""
            if node is not None and node.mocap is not None:
                node.publish_mocap(pose)
            next_t += MOCAP_PERIOD
            time.sleep(max(0.0, next_t - time.monotonic()))

    def _odom(self) -> bytes:
        """The odometry since the node started (lock held)."""
        t = JAZZY.types
        p0, yaw0 = self.odom_origin
        p = (self.where - p0) * cmath.exp(-1j * yaw0) + self.shift
        yaw = math.remainder(self.yaw - yaw0, math.tau)
        sec, nsec = divmod(time.time_ns(), 1_000_000_000)
        header = t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec),
            frame_id=f"{self.frame_prefix}/odom")
        pose = t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=p.real, y=p.imag, z=0.0),
            orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2),
                                                          w=math.cos(yaw / 2)))
        vec = t["geometry_msgs/msg/Vector3"]
        twist = t["geometry_msgs/msg/Twist"](linear=vec(x=self.v, y=0.0, z=0.0),
                                              angular=vec(x=0.0, y=0.0, z=self.w))
        msg = t["nav_msgs/msg/Odometry"](
            header=header, child_frame_id=f"{self.frame_prefix}/base_footprint",
            pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
            twist=t["geometry_msgs/msg/TwistWithCovariance"](twist=twist,
                                                             covariance=np.zeros(36)))
        return bytes(JAZZY.serialize_cdr(msg, "nav_msgs/msg/Odometry"))

    def _mocap(self) -> bytes:
        """The robot's true pose as motion capture sees it (lock held)."""
        t = JAZZY.types
        p = self.where + self.shift
        sec, nsec = divmod(time.time_ns(), 1_000_000_000)
        msg = t["geometry_msgs/msg/PoseStamped"](
            header=t["std_msgs/msg/Header"](
                stamp=t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id="world"),
            pose=t["geometry_msgs/msg/Pose"](
                position=t["geometry_msgs/msg/Point"](x=p.real, y=p.imag, z=0.0),
                orientation=t["geometry_msgs/msg/Quaternion"](
                    x=0.0, y=0.0, z=math.sin(self.yaw / 2), w=math.cos(self.yaw / 2))))
        return bytes(JAZZY.serialize_cdr(msg, "geometry_msgs/msg/PoseStamped"))

    def _await_zero(self) -> None:
        with self.lock:
            seen = len(self.commands)
            while not any(v == w == 0.0 for _, v, w in self.commands[seen:]):
                self.commanded.wait()
            t = next(t for t, v, w in self.commands[seen:] if v == w == 0.0)
        print(f"robot {self.args.id}: zero at {t:.6f}", flush=True)

    def control(self) -> None:
        for line in sys.stdin:
            words = line.split()
            if not words:
                continue
            if words[0] == "zero":
                threading.Thread(target=self._await_zero, daemon=True).start()
                continue
            if words[0] == "die":
                with self.lock:
                    node, self.node = self.node, None
                if node is not None:
                    node.close()
            elif words[0] == "revive":
                node = Node(self)
                with self.lock:
                    self.node = node
                    self.odom_origin = (self.where, self.yaw)  # odometry from zero again
                    self.shift = 0.0
            with self.lock:
                if words[0] in ("stop", "drop"):
                    self.silent = True
                if words[0] == "drop":  # a dropout: its poses back after the seconds given
                    back = threading.Timer(float(words[1]), self._back)
                    back.daemon = True
                    back.start()
                elif words[0] == "jump":
                    self.shift += float(words[1])
                now = time.monotonic()
            print(f"robot {self.args.id}: {line.strip()} at {now:.6f}", flush=True)

    def _back(self) -> None:
        with self.lock:
            self.silent = False
            now = time.monotonic()
        print(f"robot {self.args.id}: poses back at {now:.6f}", flush=True)

    def report(self) -> dict[str, Any]:
        with self.lock:
            return {"id": self.args.id, "cmd_type": self.node.cmd_type if self.node else None,
                    "last_command": list(self.cmd), "commands": self.commands,
                    "trace": self.trace, "lab_pose": [self.where.real, self.where.imag, self.yaw],
                    "checks": dict(self.checks)}


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tests.fleet.turtlebot3",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--id", type=int, required=True)
    p.add_argument("--namespace", help="default /robot<id>")
    p.add_argument("--domain", type=int, default=0, help="ROS_DOMAIN_ID")
    p.add_argument("--router", default="tcp/127.0.0.1:7447", help="the router to connect to")
    p.add_argument("--start", type=float, nargs=3, default=(0.0, 0.0, 0.0),
                   metavar=("X", "Y", "YAW"), help="where it stands in the lab (m, rad)")
    p.add_argument("--unstamped", action="store_true",
                   help="enable_stamped_cmd_vel: false (Humble's burger.yaml): Twist")
    p.add_argument("--mocap", metavar="TOPIC",
                   help="also publish its true pose (PoseStamped) here, as motion capture")
    p.add_argument("--lag", type=float, default=0.1, help="motor time constant (s)")
    p.add_argument("--report", type=Path, required=True)
    args = p.parse_args(argv)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    robot = TurtleBot(args)
    loops = [robot.physics, robot.odometry, robot.control]
    for f in [*loops, robot.motion_capture] if args.mocap else loops:
        threading.Thread(target=f, daemon=True).start()
    print(f"robot {args.id}: turtlebot3_node up on {args.router} (eclipse-zenoh "
          f"{version('eclipse-zenoh')}, cmd_vel as {robot.node.cmd_type if robot.node else '?'})",
          flush=True)
    stop.wait()
    robot.stopping.set()
    args.report.write_text(json.dumps(robot.report()))
    with robot.lock:
        node = robot.node
    if node is not None:
        node.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
