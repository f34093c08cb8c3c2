"""A teleop node, as a stand-in: what ``teleop_twist_keyboard`` puts on the wire (a node
publishing ``geometry_msgs/msg/Twist`` on a topic), written with zenoh-ros2-sdk, ROBOTIS's
independent rmw_zenoh implementation (not this project's ``bus.ros2``), its message
definition and type hash from rosbags' Jazzy store (FACTS: offline it cannot fetch them).

``python -m tests.leader.teleop ROUTER_PORT TOPIC``: prints ``teleop: up`` once its node and
publisher are declared; then each line ``VX WZ`` on stdin (m/s, rad/s) is what it publishes
every 50 ms from then on. It runs until killed.
"""

from __future__ import annotations

import sys
import threading
import time

from rosbags.typesys import Stores, get_typestore
from zenoh_ros2_sdk import ROS2Publisher

TWIST = "geometry_msgs/msg/Twist"


def main() -> int:
    port, topic = int(sys.argv[1]), sys.argv[2]
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    pub = ROS2Publisher(topic, TWIST, msg_definition=jazzy.generate_msgdef(TWIST, ros_version=2)[0],
                        node_name="teleop_twist_keyboard", router_ip="127.0.0.1",
                        router_port=port, type_hash=str(jazzy.hash_rihs01(TWIST)))
    vector3 = jazzy.types["geometry_msgs/msg/Vector3"]
    speed = [0.0, 0.0]
    lock = threading.Lock()

    def read() -> None:
        for line in sys.stdin:
            vx, wz = (float(v) for v in line.split())
            with lock:
                speed[:] = [vx, wz]

    threading.Thread(target=read, daemon=True).start()
    print("teleop: up", flush=True)
    while True:
        with lock:
            vx, wz = speed
        pub.publish(linear=vector3(x=vx, y=0.0, z=0.0), angular=vector3(x=0.0, y=0.0, z=wz))
        time.sleep(0.05)  # the stand-in's publishing rate, as a joystick node's timer


if __name__ == "__main__":
    sys.exit(main())
