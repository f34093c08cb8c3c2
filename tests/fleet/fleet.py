"""The stand-in fleet (see the package docstring): robots, their router, their ROS 2 side."""

from __future__ import annotations

import argparse
import cmath
import itertools
import json
import math
import signal
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import zenoh
from rosbags.typesys import Stores, get_typestore
from zenoh_ros2_sdk import ROS2Publisher, ROS2Subscriber, ZenohSession

from swarm.config.model import Config, load_config
from swarm.config.ros2 import PlantKind

JAZZY = get_typestore(Stores.ROS2_JAZZY)
PHYSICS_HZ = 100.0
POSE_HZ = 50.0
MOCAP_HZ = 100.0
"""PoseStamped as a motion-capture driver streams it: the system's frame rate (100-360 Hz)."""


def sdk_types(ros_type: str) -> dict[str, Any]:
    """What the SDK needs offline: the definition (else it runs `git clone`) and rosbags'
    RIHS01 hash (its own offline hash is wrong: it cannot read the nested types)."""
    return {"msg_definition": JAZZY.generate_msgdef(ros_type, ros_version=2)[0],
            "type_hash": str(JAZZY.hash_rihs01(ros_type))}


@dataclass
class Robot:
    """One TurtleBot: its true pose in the lab (metres, yaw from +x), its commanded and
    actual velocities, and what it publishes."""

    id: int
    where: complex
    yaw: float
    start: tuple[complex, float]
    v: float = 0.0
    w: float = 0.0
    cmd: tuple[float, float] = (0.0, 0.0)
    commands: list[tuple[float, float, float]] = field(default_factory=list)
    """(monotonic s, v, ω) of every command received."""
    silent: bool = False
    shift: float = 0.0

    def published(self, relative: bool) -> tuple[float, float, float]:
        """Its pose as its pose topic says it: in the lab frame, or from its start."""
        p, yaw = self.where + self.shift, self.yaw
        if relative:
            p0, yaw0 = self.start
            p, yaw = (p - p0) * cmath.exp(-1j * yaw0), yaw - yaw0
        return p.real, p.imag, math.remainder(yaw, math.tau)


class Fleet:
    def __init__(self, cfg: Config, host: str, port: int, lag: float) -> None:
        self.cfg, self.lag = cfg, lag
        r = cfg.ros2
        self.relative = r.pose_frame == "start"
        m = r.metres_per_unit
        x0, y0, phi0 = (0.0, 0.0, 0.0) if self.relative else r.origin
        self.robots: dict[int, Robot] = {}
        real = cfg.robot_ids_on(PlantKind.ROS2)  # a config's virtual robots are the world's
        for rc in (rc for rc in cfg.robots if rc.id in real):
            x, y, th = rc.start
            p = complex(x0, y0) + m * cmath.exp(1j * phi0) * complex(x, y)
            yaw = th + math.pi / 2 + phi0
            self.robots[rc.id] = Robot(rc.id, p, yaw, (p, yaw))
        self.lock = threading.Lock()
        self.commanded = threading.Condition(self.lock)
        self.min_distance = math.inf
        self.stopping = threading.Event()
        self._subs = [
            ROS2Subscriber(r.cmd_topic_of(i), r.cmd_type.value, self._on_cmd(i),
                           node_name=f"turtlebot{i}", domain_id=r.domain_id, router_ip=host,
                           router_port=port, **sdk_types(r.cmd_type.value))
            for i in self.robots]
        self.pose_type = r.pose.ros_type
        self.pose_hz = MOCAP_HZ if self.pose_type == "geometry_msgs/msg/PoseStamped" else POSE_HZ
        self._pubs = {
            i: ROS2Publisher(r.pose_topic_of(i), self.pose_type, node_name=f"turtlebot{i}",
                             domain_id=r.domain_id, router_ip=host, router_port=port,
                             **sdk_types(self.pose_type))
            for i in self.robots}

    def _on_cmd(self, robot: int) -> Any:
        def on_cmd(msg: Any) -> None:
            t = getattr(msg, "twist", msg)
            with self.lock:
                r = self.robots[robot]
                r.cmd = (float(t.linear.x), float(t.angular.z))
                r.commands.append((time.monotonic(), *r.cmd))
                self.commanded.notify_all()

        return on_cmd

    def physics(self) -> None:
        """The unicycle at 100 Hz; each velocity follows its command with time constant lag."""
        dt = 1.0 / PHYSICS_HZ
        keep = math.exp(-dt / self.lag)
        m = self.cfg.ros2.metres_per_unit
        next_t = time.monotonic()
        while not self.stopping.is_set():
            with self.lock:
                for r in self.robots.values():
                    r.v = keep * r.v + (1 - keep) * r.cmd[0]
                    r.w = keep * r.w + (1 - keep) * r.cmd[1]
                    r.where += dt * r.v * cmath.exp(1j * r.yaw)
                    r.yaw += dt * r.w
                for a, b in itertools.combinations(self.robots.values(), 2):
                    self.min_distance = min(self.min_distance, abs(a.where - b.where) / m)
            next_t += dt
            time.sleep(max(0.0, next_t - time.monotonic()))

    def publish(self) -> None:
        """Every robot's pose at its rate (unless it was silenced)."""
        next_t = time.monotonic()
        while not self.stopping.is_set():
            with self.lock:
                out = [(i, r.published(self.relative), r.v, r.w)
                       for i, r in self.robots.items() if not r.silent]
            for i, pose, v, w in out:
                self._pubs[i].publish(**self._pose_fields(pose, v, w))
            next_t += 1.0 / self.pose_hz
            time.sleep(max(0.0, next_t - time.monotonic()))

    def _pose_fields(self, pose: tuple[float, float, float], v: float, w: float
                     ) -> dict[str, Any]:
        t = JAZZY.types
        x, y, yaw = pose
        sec, nsec = divmod(time.time_ns(), 1_000_000_000)
        header = t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](
            sec=sec, nanosec=nsec), frame_id="odom")
        p = t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
            orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2),
                                                          w=math.cos(yaw / 2)))
        if self.pose_type == "geometry_msgs/msg/PoseStamped":
            return {"header": header, "pose": p}
        vec = t["geometry_msgs/msg/Vector3"]
        twist = t["geometry_msgs/msg/Twist"](linear=vec(x=v, y=0.0, z=0.0),
                                              angular=vec(x=0.0, y=0.0, z=w))
        return {"header": header, "child_frame_id": "base_footprint",
                "pose": t["geometry_msgs/msg/PoseWithCovariance"](pose=p,
                                                                  covariance=np.zeros(36)),
                "twist": t["geometry_msgs/msg/TwistWithCovariance"](twist=twist,
                                                                    covariance=np.zeros(36))}

    def _await_zero(self, robot: Robot) -> None:
        with self.lock:
            seen = len(robot.commands)
            while not any(v == w == 0.0 for _, v, w in robot.commands[seen:]):
                self.commanded.wait()
            t = next(t for t, v, w in robot.commands[seen:] if v == w == 0.0)
        print(f"fleet: robot {robot.id} zero at {t:.6f}", flush=True)

    def control(self) -> None:
        """From stdin: ``stop ID``, ``drop ID S``, ``jump ID DX`` (faults), ``zero ID`` (say
        when robot ID is next sent zero velocity)."""
        for line in sys.stdin:
            words = line.split()
            if not words:
                continue
            if words[0] == "zero":
                threading.Thread(target=self._await_zero, args=(self.robots[int(words[1])],),
                                 daemon=True).start()
                continue
            with self.lock:
                robot = self.robots[int(words[1])]
                if words[0] in ("stop", "drop"):
                    robot.silent = True
                if words[0] == "drop":  # a dropout: its poses back after the seconds given
                    back = threading.Timer(float(words[2]), self._back, args=(robot,))
                    back.daemon = True
                    back.start()
                elif words[0] == "jump":
                    robot.shift += float(words[2])
                now = time.monotonic()
            print(f"fleet: {line.strip()} at {now:.6f}", flush=True)

    def _back(self, robot: Robot) -> None:
        with self.lock:
            robot.silent = False
            now = time.monotonic()
        print(f"fleet: robot {robot.id} poses back at {now:.6f}", flush=True)

    def report(self) -> dict[str, Any]:
        m = self.cfg.ros2.metres_per_unit
        with self.lock:
            robots = {str(i): {"last_command": list(r.cmd), "commands": r.commands,
                               "pose": [r.where.real / m, r.where.imag / m]}
                      for i, r in self.robots.items()}
            final = {f"{a.id}-{b.id}": abs(a.where - b.where) / m
                     for a, b in itertools.combinations(self.robots.values(), 2)}
        return {"robots": robots, "final_distances": final, "min_distance": self.min_distance}

    def close(self) -> None:
        """The SDK's entities, then its (shared) session."""
        for e in [*self._subs, *self._pubs.values()]:
            e.close()
        ZenohSession.get_instance().close()


def _router(endpoint: str) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"router"')
    conf.insert_json5("listen/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tests.fleet", description=__doc__)
    p.add_argument("config", help="a config with [plant] kind = \"ros2\"")
    p.add_argument("--listen", default="tcp/127.0.0.1:7447",
                   help="the robots' router endpoint (as rmw_zenohd's)")
    p.add_argument("--lag", type=float, default=0.1, help="actuation time constant (s)")
    p.add_argument("--report", type=Path, help="write the commands and distances here (JSON)")
    args = p.parse_args(argv)
    cfg = load_config(args.config)
    host, _, port = args.listen.removeprefix("tcp/").rpartition(":")
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    router = _router(args.listen)
    fleet = Fleet(cfg, host, int(port), args.lag)
    threads = [threading.Thread(target=f, daemon=True)
               for f in (fleet.physics, fleet.publish, fleet.control)]
    for t in threads:
        t.start()
    print(f"fleet: {len(fleet.robots)} robots on {args.listen} (domain {cfg.ros2.domain_id}, "
          f"{fleet.pose_type} on {', '.join(cfg.ros2.pose_topic_of(i) for i in fleet.robots)})",
          flush=True)
    stop.wait()
    fleet.stopping.set()
    rep = fleet.report()
    for i, r in rep["robots"].items():
        v, w = r["last_command"]
        print(f"fleet: robot {i}: last command v = {v:g} m/s, ω = {w:g} rad/s "
              f"({len(r['commands'])} received)")
    print("fleet: final distances " + ", ".join(f"{k} {d:.2f}"
                                                for k, d in rep["final_distances"].items())
          + f" (min over the run {rep['min_distance']:.2f}) {cfg.run.length_unit}", flush=True)
    if args.report is not None:
        args.report.write_text(json.dumps(rep))
    fleet.close()
    router.close()
    return 0
