"""The bridge's ROS 2 wire, byte for byte: keys and hashes as a real Jazzy system prints them,
CDR as rosbags serialises it, attachments and liveliness tokens as rmw_zenoh (and ROBOTIS's
independent zenoh-ros2-sdk) parse them; keys, name mangling, Twist CDR and RIHS01 hashes
against two more implementations we did not write (pamoja-ros2, ros2-pyterfaces); GIDs as
rmw_zenoh derives them (XXH3-128, low then high 64 bits)."""

from __future__ import annotations

import math
import struct
import subprocess
import sys

import numpy as np
import pytest
from pamoja import ros2 as pamoja
from ros2_pyterfaces import core as pyterfaces
from ros2_pyterfaces.core.geometry_msgs import msg as pyterfaces_geometry
from ros2_pyterfaces.core.nav_msgs import msg as pyterfaces_nav
from rosbags.typesys import Stores, get_typestore
from zenoh_ros2_sdk.attachment import Attachment as SdkAttachment
from zenoh_ros2_sdk.discovery import _parse_liveliness_keyexpr
from zenoh_ros2_sdk.entity import NodeEntity
from zenoh_ros2_sdk.keyexpr import node_liveliness_keyexpr
from zenoh_ros2_sdk.qos import QosDurability, QosProfile, QosReliability

from bus.ros2.messages import decode, encode, planar_pose, twist, type_hash
from bus.ros2.wire import (
    QOS_BEST_EFFORT,
    QOS_RELIABLE,
    Attachment,
    endpoint_token,
    gid_of,
    node_token,
    topic_key,
)

JAZZY = get_typestore(Stores.ROS2_JAZZY)

# What `ros2 topic info -v` prints on ROS 2 Jazzy (FACTS.md, checked on a real system).
TWIST_HASH = "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
ODOMETRY_HASH = "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0"


def test_keys_and_hashes_are_the_jazzy_values() -> None:
    assert type_hash("geometry_msgs/msg/Twist") == TWIST_HASH
    assert type_hash("nav_msgs/msg/Odometry") == ODOMETRY_HASH
    assert topic_key(0, "/robot1/cmd_vel", "geometry_msgs/msg/Twist") == (
        f"0/robot1/cmd_vel/geometry_msgs::msg::dds_::Twist_/{TWIST_HASH}")
    assert topic_key(7, "/robot3/odom", "nav_msgs/msg/Odometry") == (
        f"7/robot3/odom/nav_msgs::msg::dds_::Odometry_/{ODOMETRY_HASH}")


def test_twist_cdr_is_rosbags_and_the_cdr_layout() -> None:
    msg = twist(0.125, -0.5, "geometry_msgs/msg/Twist")
    vec = JAZZY.types["geometry_msgs/msg/Vector3"]
    ref = JAZZY.types["geometry_msgs/msg/Twist"](linear=vec(x=0.125, y=0.0, z=0.0),
                                                  angular=vec(x=0.0, y=0.0, z=-0.5))
    data = encode(msg, "geometry_msgs/msg/Twist")
    assert data == bytes(JAZZY.serialize_cdr(ref, "geometry_msgs/msg/Twist"))
    # CDR_LE encapsulation header, then six float64 little-endian.
    assert data == b"\x00\x01\x00\x00" + struct.pack("<6d", 0.125, 0, 0, 0, 0, -0.5)


def test_twist_stamped_cdr_is_rosbags() -> None:
    t = "geometry_msgs/msg/TwistStamped"
    msg = twist(0.2, 0.3, t, frame_id="base_link", stamp_ns=12_000_000_345)
    data = encode(msg, t)
    back = JAZZY.deserialize_cdr(data, t)
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == (12, 345)
    assert back.header.frame_id == "base_link"
    assert (back.twist.linear.x, back.twist.angular.z) == (0.2, 0.3)
    assert data == bytes(JAZZY.serialize_cdr(back, t))


@pytest.mark.parametrize("ros_type", ["nav_msgs/msg/Odometry", "geometry_msgs/msg/PoseStamped"])
def test_planar_pose_of_odometry_and_pose_stamped(ros_type: str) -> None:
    t = JAZZY.types
    pose = t["geometry_msgs/msg/Pose"](
        position=t["geometry_msgs/msg/Point"](x=1.5, y=-2.0, z=0.0),
        orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(1.2),
                                                      w=math.cos(1.2)))
    header = t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=0, nanosec=0),
                                       frame_id="odom")
    if ros_type == "geometry_msgs/msg/PoseStamped":
        msg = t[ros_type](header=header, pose=pose)
    else:
        zero = t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
        msg = t[ros_type](
            header=header, child_frame_id="base_footprint",
            pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
            twist=t["geometry_msgs/msg/TwistWithCovariance"](
                twist=t["geometry_msgs/msg/Twist"](linear=zero, angular=zero),
                covariance=np.zeros(36)))
    p = planar_pose(decode(bytes(JAZZY.serialize_cdr(msg, ros_type)), ros_type))
    assert (p.x, p.y) == (1.5, -2.0)
    assert p.yaw == pytest.approx(2.4, abs=1e-12)


def test_attachment_layout_and_the_sdk_reads_it() -> None:
    gid = bytes(range(16))
    data = Attachment(42, 1_700_000_000_123_456_789, gid).encode()
    assert data == struct.pack("<qqB", 42, 1_700_000_000_123_456_789, 16) + gid
    sdk = SdkAttachment.from_bytes(data)
    assert (sdk.sequence_id, sdk.timestamp_ns, sdk.gid) == (42, 1_700_000_000_123_456_789, gid)
    assert Attachment.decode(SdkAttachment(7, 9, gid).to_bytes()) == Attachment(7, 9, gid)
    with pytest.raises(ValueError, match="gid length"):
        Attachment.decode(data[:-1])


def test_liveliness_tokens_parse_as_rmw_zenoh_and_the_sdk() -> None:
    zid = "c700efac82df557fcdfe11894cbb9f87"
    nn = node_token(0, zid, 0, "/", "swarm_bridge")
    assert nn == f"@ros2_lv/0/{zid}/0/0/NN/%/%/swarm_bridge"
    mp = endpoint_token("MP", 0, zid, 0, 2, "/", "swarm_bridge", "/robot1/cmd_vel",
                        "geometry_msgs/msg/Twist", QOS_RELIABLE)
    # rmw_zenoh's 13 components: admin space, domain, zid, node id, entity id, kind, enclave,
    # namespace, node, topic, type, hash, qos.
    assert mp.split("/") == ["@ros2_lv", "0", zid, "0", "2", "MP", "%", "%", "swarm_bridge",
                             "%robot1%cmd_vel", "geometry_msgs::msg::dds_::Twist_",
                             TWIST_HASH,
                             "1:2:1,10:9223372036,854775807:9223372036,854775807:1,9223372036,"
                             "854775807"]
    info = _parse_liveliness_keyexpr(mp)
    assert info is not None
    assert (info["kind"], info["node_name"], info["qualified_name"], info["type_hash"]) == (
        "MP", "swarm_bridge", "/robot1/cmd_vel", TWIST_HASH)
    # The SDK parses endpoint tokens only; its node token is built the same way as ours.
    assert nn == node_liveliness_keyexpr(NodeEntity(0, zid, 0, "swarm_bridge", "/"))
    pub_qos, sub_qos = QosProfile.decode(QOS_RELIABLE), QosProfile.decode(QOS_BEST_EFFORT)
    assert pub_qos.reliability is QosReliability.RELIABLE and pub_qos.history_depth == 10
    assert sub_qos.reliability is QosReliability.BEST_EFFORT
    assert sub_qos.durability is QosDurability.VOLATILE


# Every QoS field written: reliability, durability, history and depth, then deadline,
# lifespan and the liveliness lease at RMW_DURATION_INFINITE (INT64_MAX ns as sec, nsec).
INFINITE = "9223372036,854775807"


def test_every_qos_field_is_written_out() -> None:
    assert f"1:2:1,10:{INFINITE}:{INFINITE}:1,{INFINITE}" == QOS_RELIABLE
    assert f"2:2:1,10:{INFINITE}:{INFINITE}:1,{INFINITE}" == QOS_BEST_EFFORT
    sec, nsec = map(int, INFINITE.split(","))
    assert sec * 1_000_000_000 + nsec == 2**63 - 1
    assert all(f != "" for f in QOS_RELIABLE.replace(",", ":").split(":"))


def test_gid_is_xxh3_128_of_the_token_low_then_high() -> None:
    # XXH3-128 of the empty input is 99aa06d3014798d8 6001c324468d497f (high, low: xxHash's
    # reference vector); rmw_zenoh copies low64 then high64, each in memory order (LE).
    assert gid_of("") == bytes.fromhex("7f498d4624c30160" "d8984701d306aa99")
    token = endpoint_token("MP", 0, "c700efac82df557fcdfe11894cbb9f87", 0, 2, "/",
                           "swarm_bridge", "/robot1/cmd_vel", "geometry_msgs/msg/Twist",
                           QOS_RELIABLE)
    assert len(gid_of(token)) == 16 and gid_of(token) != gid_of(token + "x")


@pytest.mark.parametrize("ros_type", ["geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped",
                                      "nav_msgs/msg/Odometry", "geometry_msgs/msg/PoseStamped"])
def test_keys_and_hashes_agree_with_pamoja_and_ros2_pyterfaces(ros_type: str) -> None:
    schema = {"geometry_msgs/msg/Twist": pyterfaces_geometry.Twist,
              "geometry_msgs/msg/TwistStamped": pyterfaces_geometry.TwistStamped,
              "nav_msgs/msg/Odometry": pyterfaces_nav.Odometry,
              "geometry_msgs/msg/PoseStamped": pyterfaces_geometry.PoseStamped}[ros_type]
    assert type_hash(ros_type) == pyterfaces.hash_rihs01(schema)
    assert topic_key(3, "/robot2/cmd_vel", ros_type) == pamoja.entity_key(
        3, "/robot2/cmd_vel", ros_type, type_hash(ros_type))
    token = endpoint_token("MS", 3, "ab12", 0, 4, "/robot2", "turtlebot3_node",
                           "/robot2/cmd_vel", ros_type, QOS_RELIABLE)
    parts = token.split("/")
    assert parts[7:11] == [pamoja.percent_mangle("/robot2"), "turtlebot3_node",
                           pamoja.percent_mangle("/robot2/cmd_vel"),
                           pamoja.dds_type_name(ros_type)]


def test_twist_cdr_agrees_with_pamoja() -> None:
    data = encode(twist(0.125, -0.5, "geometry_msgs/msg/Twist"), "geometry_msgs/msg/Twist")
    assert data == bytes(pamoja.twist_to_cdr((0.125, 0.0, 0.0), (0.0, 0.0, -0.5)))
    # A TwistStamped's twist is the same bytes after its header (aligned to 8).
    stamped = encode(twist(0.125, -0.5, "geometry_msgs/msg/TwistStamped", frame_id="base_link",
                           stamp_ns=5), "geometry_msgs/msg/TwistStamped")
    assert stamped.endswith(data[4:])


@pytest.mark.parametrize("module", ["bus.ros2.wire", "bus.ros2.messages", "bus.ros2.preflight",
                                    "runlog.rosbag.export"])
def test_the_wire_and_what_reads_it_offline_load_no_zenoh(module: str) -> None:
    """The wire, the messages, the pre-flight's judging and the offline rosbag export load
    nothing of Zenoh (a fresh interpreter's ``sys.modules``), and a name round-trips."""
    code = (f"import sys, {module}\n"
            "from bus.ros2.wire import mangle, unmangle\n"
            "assert unmangle(mangle('/robot1/cmd_vel')) == '/robot1/cmd_vel'\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'zenoh'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"
