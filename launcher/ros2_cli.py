"""``swarm ros2 graph CONFIG``: the pre-flight check a lab runs with its robots switched on.

What the bridge would see on the robots' router(s), like ``ros2 node list`` and
``ros2 topic list -v`` without a ROS 2 install: the nodes, every topic with its types, hashes
and endpoints, and for each robot of the config its pose rate and age and its cmd topic's
subscribers and any other node publishing on it, judged as the world judges them before a run
(:mod:`bus.ros2.preflight`); the
config's virtual robots (``plant = "sim"``) are not asked after. It declares no ROS 2 entity
on the robots' side (no graph token; its pose subscribers are plain Zenoh ones). Exit 0 only
when every real robot is ready.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from swarm.config.argtypes import CONFIG_HELP, number_above

if TYPE_CHECKING:
    from bus.ros2.graph import GraphReader
    from bus.ros2.wire import Endpoint
    from swarm.config.model import Config

__all__ = ["cmd_graph", "register_ros2_commands"]


def cmd_graph(args: argparse.Namespace) -> int:
    # Imported here, not at the top: every `swarm` command builds this one's parser, and the
    # ROS 2 side (rosbags' type stores, Zenoh) is only this command's.
    from bus.args import config_or_report
    from bus.ros2.graph import GraphReader
    from bus.session import SessionError
    from swarm.config.ros2 import PlantKind

    cfg = config_or_report(args.config)
    if cfg is None:
        return 1
    if not cfg.robot_ids_on(PlantKind.ROS2):
        print(f"error: {args.config}: no robot is driven over ROS 2 (plant \"ros2\")",
              file=sys.stderr)
        return 1
    r = cfg.ros2
    try:
        reader = GraphReader(r.connect, r.domain_id, r.zenoh)
    except SessionError as err:
        print(f"error: the robots' router: {err}", file=sys.stderr)
        return 1
    try:
        for i in cfg.robot_ids_on(PlantKind.ROS2):
            reader.watch_topic(r.pose_topic_of(i), r.pose.ros_type)
        time.sleep(args.wait)  # the listening window is what a rate is measured over
        lines, ready = report(cfg, reader, args.wait)
    finally:
        reader.close()
    print("\n".join(lines))
    return 0 if ready else 1


def report(cfg: Config, reader: GraphReader, window: float) -> tuple[list[str], bool]:
    """The graph and each robot's readiness, as lines; whether every robot is ready."""
    from bus.ros2.preflight import driven_clause, drivers, nodes_seen, readiness
    from bus.ros2.wire import qos_text
    from swarm.config.ros2 import PlantKind

    r = cfg.ros2
    entities = reader.graph.entities()
    now = reader.clock()
    nodes = sorted({e.node_name for e in entities if e.kind == "NN"})
    lines = [f"robots' graph on {', '.join(r.connect)} (domain {r.domain_id}), "
             f"{window:g} s: {len(nodes)} nodes"]
    lines += [f"  {n}" for n in nodes]
    topics: dict[tuple[str, str, str], list[Endpoint]] = {}
    for e in entities:
        if e.topic is not None and e.kind in ("MP", "MS"):
            topics.setdefault((e.topic, str(e.ros_type), str(e.type_hash)), []).append(e)
    lines.append(f"topics: {len(topics)}")
    for (topic, ros_type, type_hash), ends in sorted(topics.items()):
        lines.append(f"  {topic} [{ros_type}] {type_hash}")
        for e in sorted(ends, key=lambda e: (e.kind, e.node_name)):
            role = "publisher" if e.kind == "MP" else "subscriber"
            lines.append(f"    {role} {e.node_name} ({qos_text(str(e.qos))})")
    lines.append("robots:")
    all_ready = True
    for i in cfg.robot_ids_on(PlantKind.ROS2):
        arrivals = reader.arrivals(r.pose_topic_of(i))
        x = readiness(r, i, entities, bool(arrivals))
        others = drivers(r, i, entities, x.cmd_type)
        all_ready &= x.ready and (r.shared or not others)
        pose = (f"pose {r.pose_topic_of(i)} {_rate(arrivals, window)}, last "
                f"{now - arrivals[-1]:.2f} s ago" if arrivals
                else f"pose {r.pose_topic_of(i)}: nothing heard")
        cmd = (f"cmd {r.cmd_topic_of(i)} subscribed as {x.cmd_type} by {', '.join(x.cmd_by)}"
               if x.cmd_type is not None else f"cmd {r.cmd_topic_of(i)}")
        if x.ready and others and not r.shared:
            lines.append(f"  robot {i}: TAKEN: {driven_clause(r, i, others)}; {pose}; {cmd}")
        elif x.ready:
            shared = f"; also published on by {', '.join(sorted(others))}" if others else ""
            lines.append(f"  robot {i}: ready; {pose}; {cmd}{shared}")
        else:
            lines.append(f"  robot {i}: NOT READY: {'; '.join(x.problems)} "
                         f"({nodes_seen(r, i, entities)}); {pose}")
    lines.append("every robot ready" if all_ready else "not every robot is ready and free: "
                 "swarm up would stop before the start")
    return lines, all_ready


def _rate(arrivals: list[float], window: float) -> str:
    return f"{len(arrivals) / window:.1f} Hz"


def register_ros2_commands(add: Callable[..., Any]) -> None:
    """Adds ``swarm ros2 graph`` to the `swarm` parser."""
    sp = add("ros2", None, "the ROS 2 robots' side of a config with [plant] kind = \"ros2\"")
    sub = sp.add_subparsers(dest="ros2_command", required=True, metavar="COMMAND",
                            help="graph: the pre-flight check")
    line = ("pre-flight: the robots' ROS 2 graph (nodes, topics, types, hashes), each robot's "
            "pose rate and age and cmd subscription; exit 0 only when every robot is ready")
    p = sub.add_parser("graph", help=line, description=line)
    p.set_defaults(parser=p)
    p.add_argument("config", help=CONFIG_HELP)
    p.add_argument("--wait", type=number_above(0, float), default=2.0, metavar="S",
                   help="seconds to listen before reporting (default 2)")
    p.set_defaults(fn=cmd_graph)
