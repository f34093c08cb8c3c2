"""ROS 2 messages without a session: Jazzy's definitions, CDR, type hashes, and the few
messages the bridge makes or reads (a velocity command, a planar pose).

rosbags' Jazzy typestore gives the types, their CDR (little-endian, with the 4-byte
encapsulation header) and their RIHS01 hashes (``hash_rihs01``, what ``ros2 topic info -v``
prints); nothing of either is written here. No Zenoh: the offline rosbag export
(:mod:`runlog.rosbag`) builds its messages with these too.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

from rosbags.typesys import Stores, get_typestore

__all__ = ["TYPESTORE", "PlanarPose", "decode", "encode", "planar_pose", "twist", "type_hash"]

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
"""The message definitions of ROS 2 Jazzy (rosbags): types, CDR, RIHS01 hashes."""


def type_hash(ros_type: str) -> str:
    """The RIHS01 hash of the Jazzy type description (what ``ros2 topic info -v`` prints);
    raises KeyError for a type not in the Jazzy store."""
    return str(TYPESTORE.hash_rihs01(ros_type))


def encode(msg: Any, ros_type: str) -> bytes:
    """A message of the Jazzy typestore as CDR bytes (zenoh's put wants bytes)."""
    return bytes(TYPESTORE.serialize_cdr(msg, ros_type))


def decode(data: bytes, ros_type: str) -> Any:
    """CDR bytes as a message of the Jazzy typestore; raises rosbags' ``SerdeError`` on a
    malformed payload."""
    return TYPESTORE.deserialize_cdr(data, ros_type)


def _stamp(ns: int) -> Any:
    sec, nsec = divmod(ns, 1_000_000_000)
    return TYPESTORE.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)


def twist(v: float, omega: float, ros_type: str, *, frame_id: str = "",
          stamp_ns: int = 0) -> Any:
    """A ``geometry_msgs/msg/Twist`` (or ``TwistStamped``) of forward speed ``v`` (m/s) and
    yaw rate ``omega`` (rad/s): a planar base's velocity command."""
    t = TYPESTORE.types
    vec = t["geometry_msgs/msg/Vector3"]
    msg = t["geometry_msgs/msg/Twist"](linear=vec(x=v, y=0.0, z=0.0),
                                        angular=vec(x=0.0, y=0.0, z=omega))
    if ros_type == "geometry_msgs/msg/Twist":
        return msg
    header = t["std_msgs/msg/Header"](stamp=_stamp(stamp_ns), frame_id=frame_id)
    return t["geometry_msgs/msg/TwistStamped"](header=header, twist=msg)


class PlanarPose(NamedTuple):
    """A robot's pose in its ROS 2 frame: metres, yaw in rad from +x (REP 103)."""

    x: float
    y: float
    yaw: float


def planar_pose(msg: Any) -> PlanarPose:
    """The planar pose of an ``Odometry`` or ``PoseStamped`` (its quaternion's yaw)."""
    pose = msg.pose.pose if hasattr(msg, "child_frame_id") else msg.pose
    q = pose.orientation
    yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    return PlanarPose(float(pose.position.x), float(pose.position.y), yaw)
