"""Is each robot ready to be driven, and by this run alone? Its ROS 2 graph against the
config, before and during a run.

A robot is ready when its command topic has a subscription of a type the bridge sends (the
config's ``[ros2] cmd_type``; with ``"auto"`` whichever of ``Twist`` and ``TwistStamped`` the
robot subscribes, refused if it subscribes none or both), with the type hash of the bridge's
definitions (a different one is a different Zenoh key: nothing would arrive), and its pose
topic has a publisher of the pose type. It is free when no node but this run's publishes on
its command topic as that type (:func:`drivers`; unless ``[ros2] shared``). Both
:mod:`simworld.plants.ros2` (which refuses to start otherwise) and ``swarm ros2 graph`` (the
lab's pre-flight check) ask here; nothing here talks to Zenoh.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass

from swarm.config.ros2 import CmdType, Ros2Config

from .messages import type_hash
from .wire import Endpoint

__all__ = ["Readiness", "driven_clause", "driver_line", "drivers", "nodes_seen", "problem_line",
           "readiness", "sendable"]

SENDABLE = (CmdType.TWIST.value, CmdType.TWIST_STAMPED.value)
"""What ``cmd_type = "auto"`` chooses between."""


def sendable(r: Ros2Config) -> tuple[str, ...]:
    """The command types the config lets the bridge send."""
    return SENDABLE if r.cmd_type is CmdType.AUTO else (r.cmd_type.value,)


@dataclass(frozen=True)
class Readiness:
    """One robot's readiness in the graph: the type its commands go out as, or what is
    wrong."""

    robot: int
    cmd_type: str | None
    """The type its commands go out as (None: no subscription the bridge can serve)."""
    cmd_by: tuple[str, ...]
    """The nodes subscribing its cmd topic as that type."""
    problems: tuple[str, ...]
    """What is wrong, one clause each; empty when it is ready."""

    @property
    def ready(self) -> bool:
        """Nothing is wrong."""
        return not self.problems


def _fits(e: Endpoint, wanted: tuple[str, ...]) -> bool:
    return e.ros_type in wanted and e.type_hash == _jazzy_hash(str(e.ros_type))


def _jazzy_hash(ros_type: str) -> str | None:
    try:
        return type_hash(ros_type)
    except KeyError:  # not a type of the Jazzy store
        return None


def _as(endpoints: list[Endpoint]) -> str:
    """``X by /a, /b; Y (type hash H, not Jazzy's J) by /c``: what a topic is used as, by whom."""
    by: dict[str, list[str]] = {}
    for e in endpoints:
        what, jazzy = str(e.ros_type), _jazzy_hash(str(e.ros_type))
        if jazzy is not None and e.type_hash != jazzy:
            what += f" (type hash {e.type_hash}, not Jazzy's {jazzy})"
        nodes = by.setdefault(what, [])
        if e.node_name not in nodes:
            nodes.append(e.node_name)
    return "; ".join(f"{what} by {', '.join(nodes)}" for what, nodes in by.items())


def readiness(r: Ros2Config, robot: int, entities: list[Endpoint], posed: bool) -> Readiness:
    """Robot ``robot``'s readiness in a graph; ``posed``: a pose of it has arrived."""
    problems: list[str] = []
    cmd_topic, pose_topic, pose_type = r.cmd_topic_of(robot), r.pose_topic_of(robot), (
        r.pose.ros_type)
    subs = [e for e in entities if e.kind == "MS" and e.topic == cmd_topic]
    wanted = sendable(r)
    fitting = sorted({str(e.ros_type) for e in subs if _fits(e, wanted)})
    cmd_type = fitting[0] if len(fitting) == 1 else None
    if not subs:
        problems.append(f"{cmd_topic} has no subscriber")
    elif not fitting and r.cmd_type is CmdType.AUTO:
        problems.append(f"{cmd_topic} is subscribed as {_as(subs)}; cmd_type \"auto\" sends "
                        "only geometry_msgs/msg/Twist or TwistStamped — set [ros2] cmd_topic "
                        "to a topic that takes one")
    elif not fitting:
        problems.append(f"{cmd_topic} is subscribed as {_as(subs)}; the config sends "
                        f"{r.cmd_type.value} — set [ros2] cmd_type")
    elif len(fitting) > 1:
        problems.append(f"{cmd_topic} is subscribed as {_as(subs)}: both types; set "
                        "[ros2] cmd_type to the one its base acts on")
    pubs = [e for e in entities if e.kind == "MP" and e.topic == pose_topic]
    if not pubs:
        problems.append(f"{pose_topic} has no publisher")
    elif not any(_fits(e, (pose_type,)) for e in pubs):
        problems.append(f"{pose_topic} is published as {_as(pubs)}; the config reads "
                        f"{pose_type} — set [ros2] pose or pose_topic")
    elif not posed:
        problems.append(f"{pose_topic} is published by "
                        f"{', '.join(sorted({e.node_name for e in pubs}))} but no pose of it "
                        "arrived")
    by = tuple(sorted({e.node_name for e in subs if e.ros_type == cmd_type}))
    return Readiness(robot, cmd_type, by, tuple(problems))


def nodes_seen(r: Ros2Config, robot: int, entities: list[Endpoint], at_most: int = 6) -> str:
    """The nodes in the robot's namespace (or, if none, any but the run's own: the bridge
    and its ``_guard`` and ``_recorder``) as a clause for its line."""
    nodes = sorted({e.node_name for e in entities if e.kind == "NN"
                    and not (e.node_name == f"/{r.node}" or e.node_name.startswith(f"/{r.node}_"))})
    ns = r.namespace_of(robot).rstrip("/") + "/"
    mine = [n for n in nodes if n.startswith(ns)]
    if mine:
        return "nodes seen: " + ", ".join(mine)
    if not nodes:
        return "no ROS 2 node seen on " + ", ".join(r.connect)
    more = f" and {len(nodes) - at_most} more" if len(nodes) > at_most else ""
    return f"no node in {ns.rstrip('/')}; nodes seen: " + ", ".join(nodes[:at_most]) + more


def problem_line(r: Ros2Config, ready: Readiness, entities: list[Endpoint]) -> str:
    """The one line for a robot that is not ready."""
    return (f"robot {ready.robot}: " + "; ".join(ready.problems) + " ("
            + nodes_seen(r, ready.robot, entities) + ")")


def drivers(r: Ros2Config, robot: int, entities: list[Endpoint], cmd_type: str | None,
            ours: Collection[str] = ()) -> set[str]:
    """The nodes, each named with its session, that publish on ``robot``'s command topic as
    ``cmd_type`` (what reaches it) from a session not in ``ours`` (this run's)."""
    return {f"{e.node_name} (session {e.zid})" for e in entities
            if e.kind == "MP" and e.topic == r.cmd_topic_of(robot) and e.ros_type == cmd_type
            and e.zid not in ours}


def driven_clause(r: Ros2Config, robot: int, nodes: set[str]) -> str:
    """Why a robot another node drives is refused (its line: :func:`driver_line`)."""
    return (f"{r.cmd_topic_of(robot)} is already published on by {', '.join(sorted(nodes))}: "
            "another run or a teleop drives it; stop it, or set [ros2] shared = true if "
            "sharing the robots is intended")


def driver_line(r: Ros2Config, robot: int, nodes: set[str]) -> str:
    """The one line refusing a robot another node drives."""
    return f"robot {robot}: {driven_clause(r, robot, nodes)}"
