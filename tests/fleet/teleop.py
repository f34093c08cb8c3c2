"""A person's teleop on one robot, as ``teleop_twist_keyboard`` drives it, written with
ROBOTIS's independent rmw_zenoh implementation (zenoh-ros2-sdk), not the bridge's code.

``python -m tests.fleet.teleop --router HOST:PORT --topic /robot1/cmd_vel --count N``
declares a node ``teleop_twist_keyboard`` with a ``geometry_msgs/msg/TwistStamped`` publisher
on the topic (its graph tokens as the SDK writes them), prints ``teleop: publishing at T``
once declared, sends N commands of ``--speed`` m/s straight ahead at ``--rate`` Hz (a key
held down), prints ``teleop: done at T``, then closes (its tokens go) and exits (T:
CLOCK_MONOTONIC, which the fleet stamps its commands with). Offline the SDK can
neither fetch the message definition nor hash it right (FACTS.md), so both come from rosbags'
Jazzy store (``msg_definition``, ``type_hash``).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

from rosbags.typesys import Stores, get_typestore
from zenoh_ros2_sdk import ROS2Publisher

STAMPED = "geometry_msgs/msg/TwistStamped"


def main(argv: Sequence[str] | None = None) -> int:
    """Declare, publish ``--count`` commands, close."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--router", required=True, metavar="HOST:PORT")
    p.add_argument("--topic", required=True)
    p.add_argument("--count", type=int, default=100)
    p.add_argument("--rate", type=float, default=10.0)
    p.add_argument("--speed", type=float, default=0.05)
    a = p.parse_args(argv)
    host, port = a.router.rsplit(":", 1)
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    definition = jazzy.generate_msgdef(STAMPED, ros_version=2)[0]
    pub = ROS2Publisher(a.topic, STAMPED, msg_definition=definition,
                        node_name="teleop_twist_keyboard", router_ip=host,
                        router_port=int(port), type_hash=str(jazzy.hash_rihs01(STAMPED)))
    t = jazzy.types
    vec, header = t["geometry_msgs/msg/Vector3"], t["std_msgs/msg/Header"]
    print(f"teleop: publishing at {time.monotonic()}", flush=True)
    period = 1.0 / a.rate
    for _ in range(a.count):
        ns = time.time_ns()
        pub.publish(header=header(stamp=t["builtin_interfaces/msg/Time"](
                        sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id=""),
                    twist=t["geometry_msgs/msg/Twist"](linear=vec(x=a.speed, y=0.0, z=0.0),
                                                       angular=vec(x=0.0, y=0.0, z=0.0)))
        time.sleep(period)  # a key repeating at its rate: the pace is the point here
    print(f"teleop: done at {time.monotonic()}", flush=True)
    pub.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
