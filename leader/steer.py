"""A virtual leader steered live from a ROS 2 ``geometry_msgs/msg/Twist`` topic (``[[leaders]]
steer``): a person's joystick or ``teleop_twist_keyboard`` drives the formation. Realtime only.

The leader holds a node on the ``[ros2]`` router (:class:`bus.ros2.node.Ros2Node`, rmw_zenoh's
wire), subscribes to the topic and watches its graph. Each tick's (u_rlv, ω_rlv) is the latest
Twist — ``linear.x`` (m/s) in the config's length unit, ``angular.z`` (rad/s, REP 103's
counter-clockwise, as eq. (1)'s θ) — scaled down to ``share`` of the wheels' limit
(:func:`swarm.law.paths.within_share`); zero while no publisher of the topic is in the graph
(it went, or never came: a Twist from before is forgotten), and with ``timeout`` once no
Twist came for that long. The pose follows by eq. (1)'s exact arc
(:func:`swarm.law.paths.steered`), and every reference is published and so logged: ``swarm
replay --verify`` recomputes every command of such a run.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from bus.ros2.graph import Graph
from bus.ros2.node import Ros2Node
from swarm.config.model import Config, metres_per_unit
from swarm.config.paths import Steer
from swarm.law.paths import within_share

__all__ = ["TWIST", "Joystick", "open_node"]

TWIST = "geometry_msgs/msg/Twist"


def open_node(cfg: Config, graph: Graph) -> Ros2Node:
    """The leader's node on the ``[ros2]`` router(s), watching the graph into ``graph``.
    Raises :class:`bus.session.SessionError` naming the router not reached."""
    r = cfg.ros2
    node = Ros2Node.open(r.connect, r.domain_id, f"{r.node}_leader", settings=r.zenoh)
    node.watch_graph(graph.on_token)
    return node


class Joystick:
    """One steered leader's velocity: the callback stores the latest Twist, the leader's loop
    asks :meth:`velocity` once a tick."""

    def __init__(self, cfg: Config, steer: Steer, node: Ros2Node, graph: Graph) -> None:
        m = cfg.robot
        self.steer, self.graph = steer, graph
        self._scale = 1.0 / (metres_per_unit(cfg.run.length_unit) or 1.0)
        self._body = (m.wheel_radius, m.axle_length, steer.share * m.max_wheel_speed)
        self._lock = threading.Lock()
        self._latest: tuple[float, float, float] | None = None
        """(u, ω) in the config's units, and the monotonic time it came."""
        node.subscribe(steer.ros_topic, TWIST, self._on_twist)

    def _on_twist(self, msg: Any) -> None:
        with self._lock:
            self._latest = (float(msg.linear.x) * self._scale, float(msg.angular.z),
                            time.monotonic())

    def velocity(self) -> tuple[float, float]:
        """(u_rlv, ω_rlv) now."""
        publishers = self.graph.endpoints("MP", self.steer.ros_topic)
        with self._lock:
            if not publishers:
                self._latest = None
            latest = self._latest
        if latest is None:
            return 0.0, 0.0
        u, w, at = latest
        if self.steer.timeout is not None and time.monotonic() - at > self.steer.timeout:
            return 0.0, 0.0
        return within_share(u, w, *self._body)
