"""rmw_zenoh's wire, pure: keys, names, graph tokens, GIDs, QoS text and the attachment.

No Zenoh here (the type hashes come from :mod:`bus.ros2.messages`, the Jazzy definitions),
so what only reads or writes names and bytes — the offline rosbag export, the pre-flight's
judging, the tests — opens and loads nothing of a session. rmw_zenoh's ``docs/design.md`` and
``rmw_zenoh_cpp/src/detail/liveliness_utils.cpp`` are the spec:

- data key ``<domain_id>/<topic without leading slash>/<DDS type name>/<RIHS01 type hash>``,
  e.g. ``0/robot1/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_9c45bf16…``;
- a publication's attachment: ``i64 sequence number | i64 source timestamp (ns) | u8 gid
  length | gid`` (little-endian; 33 bytes), the layout of rmw_zenoh_cpp 0.2.4 and later (its
  PR #601): older ones use a labelled layout and cannot read this one, so **rmw_zenoh_cpp >=
  0.2.4** is the minimum;
- an entity's GID: XXH3-128 of its liveliness token (low, then high 64 bits);
- **the token grammar** (every rmw_zenoh context declares one per node ``NN``, publisher
  ``MP``, subscription ``MS``, service ``SS`` and client ``SC``)::

      @ros2_lv/<domain>/<zid>/<node id>/<entity id>/<kind>/<enclave>/<namespace>/<node>
               [/<topic>/<DDS type>/<RIHS01 hash>/<qos>]

  each ``/`` inside a component written ``%`` (:func:`mangle`, :func:`unmangle`); a node's
  token has the first nine components, a topic endpoint's all thirteen.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import NamedTuple

import xxhash

from .messages import type_hash

__all__ = [
    "ADMIN_SPACE",
    "ENTITY_KINDS",
    "QOS_BEST_EFFORT",
    "QOS_RELIABLE",
    "Attachment",
    "Endpoint",
    "dds_type_name",
    "endpoint_token",
    "gid_of",
    "mangle",
    "node_token",
    "parse_token",
    "qos",
    "qos_text",
    "ros_type_name",
    "topic_key",
    "unmangle",
]

ADMIN_SPACE = "@ros2_lv"
"""The first component of every rmw_zenoh graph token."""
ENTITY_KINDS = {"NN": "node", "MP": "publisher", "MS": "subscription", "SS": "service",
                "SC": "client"}
"""A token's entity kinds, in words."""

_INFINITE = "9223372036,854775807"
"""``RMW_DURATION_INFINITE`` as ``sec,nsec``: rmw_zenoh's default deadline, lifespan and
liveliness lease."""


def qos(reliability: int, durability: int = 2, depth: int = 10) -> str:
    """A token's QoS as rmw_zenoh's ``keyexpr_to_qos`` reads it, **every field written**:
    ``reliability:durability:history,depth:deadline:lifespan:liveliness,lease``. rmw_zenoh
    itself writes only the fields that differ from its defaults, and its durability default
    changed between releases (TRANSIENT_LOCAL, then VOLATILE), so an empty field would mean
    different things to different robots. Values are rmw's enums: reliability 1 reliable /
    2 best effort; durability 1 transient local / 2 volatile; history 1 keep last; liveliness
    1 automatic."""
    return f"{reliability}:{durability}:1,{depth}:{_INFINITE}:{_INFINITE}:1,{_INFINITE}"


QOS_RELIABLE = qos(1)
"""Reliable, volatile, keep last 10: the bridge's command publishers."""
QOS_BEST_EFFORT = qos(2)
"""Best effort, volatile, keep last 10: the pose subscriptions (a best-effort reader matches
a sensor's best-effort and a base's reliable writer alike)."""

_RELIABILITY = {"1": "reliable", "2": "best_effort"}
_DURABILITY = {"1": "transient_local", "2": "volatile"}
_HISTORY = {"1": "keep_last", "2": "keep_all"}
_LIVELINESS = {"1": "automatic", "3": "manual_by_topic"}


def qos_text(qos: str) -> str:
    """A token's QoS in words. An empty field is rmw_zenoh's default, which has changed
    between releases (durability: transient_local, then volatile), so it is said as such."""
    fields = qos.split(":")
    if len(fields) != 6:
        return f"unreadable QoS {qos!r}"
    rel, dur, hist, _, _, live = fields
    kind, _, depth = hist.partition(",")
    words = [_RELIABILITY.get(rel, "reliability default"),
             _DURABILITY.get(dur, "durability default"),
             f"{_HISTORY.get(kind, 'keep_last')} {depth or 'default depth'}"]
    if live.split(",")[0] not in ("", "1"):
        words.append(_LIVELINESS.get(live.split(",")[0], "liveliness " + live))
    return ", ".join(words)


def dds_type_name(ros_type: str) -> str:
    """``geometry_msgs/msg/Twist`` -> ``geometry_msgs::msg::dds_::Twist_``."""
    package, kind, name = ros_type.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def ros_type_name(dds_type: str) -> str:
    """``geometry_msgs::msg::dds_::Twist_`` -> ``geometry_msgs/msg/Twist`` (what rmw_zenoh
    writes back; a name of another shape is returned as it is)."""
    parts = dds_type.split("::")
    if len(parts) == 4 and parts[2] == "dds_" and parts[3].endswith("_"):
        return f"{parts[0]}/{parts[1]}/{parts[3][:-1]}"
    return dds_type


def topic_key(domain_id: int, topic: str, ros_type: str) -> str:
    """The Zenoh key of a topic's data."""
    return f"{domain_id}/{topic.strip('/')}/{dds_type_name(ros_type)}/{type_hash(ros_type)}"


def mangle(name: str) -> str:
    """A name as one token component: each ``/`` written ``%``."""
    return name.replace("/", "%")


def unmangle(component: str) -> str:
    """A token component back to its name: each ``%`` a ``/``."""
    return component.replace("%", "/")


def node_token(domain_id: int, zid: str, node_id: int, namespace: str, node: str,
               enclave: str = "/") -> str:
    """The liveliness token of a node (``NN``)."""
    return (f"{ADMIN_SPACE}/{domain_id}/{zid}/{node_id}/{node_id}/NN/{mangle(enclave)}/"
            f"{mangle(namespace)}/{mangle(node)}")


def endpoint_token(kind: str, domain_id: int, zid: str, node_id: int, entity_id: int,
                   namespace: str, node: str, topic: str, ros_type: str, qos: str,
                   enclave: str = "/") -> str:
    """The liveliness token of a publisher (``MP``) or subscription (``MS``) of a node."""
    if kind not in ("MP", "MS"):
        raise ValueError(f"entity kind {kind!r}: a topic endpoint is MP or MS")
    return (f"{ADMIN_SPACE}/{domain_id}/{zid}/{node_id}/{entity_id}/{kind}/{mangle(enclave)}/"
            f"{mangle(namespace)}/{mangle(node)}/{mangle(topic)}/{dds_type_name(ros_type)}/"
            f"{type_hash(ros_type)}/{qos}")


def gid_of(token: str) -> bytes:
    """An entity's 16-byte GID as rmw_zenoh derives it: XXH3-128 of its token key, the low
    64 bits then the high 64 bits, each little-endian (``liveliness_utils.cpp``)."""
    return xxhash.xxh3_128_intdigest(token.encode()).to_bytes(16, "little")


@dataclass(frozen=True)
class Endpoint:
    """One entity of the graph: a node (``topic`` None) or a topic endpoint of one."""

    token: str
    zid: str
    kind: str
    namespace: str
    node: str
    topic: str | None = None
    ros_type: str | None = None
    type_hash: str | None = None
    qos: str | None = None

    @property
    def node_name(self) -> str:
        """The node's fully qualified name, e.g. ``/robot1/turtlebot3_node``."""
        return f"{self.namespace.rstrip('/')}/{self.node}"

    @property
    def gid(self) -> bytes:
        """The entity's GID (:func:`gid_of` its token)."""
        return gid_of(self.token)


def parse_token(key: str) -> Endpoint | None:
    """The entity a liveliness token names (the grammar above), or None if it is not
    rmw_zenoh's."""
    parts = key.split("/")
    if len(parts) not in (9, 13) or parts[0] != ADMIN_SPACE or parts[5] not in ENTITY_KINDS:
        return None
    zid, kind, ns, node = parts[2], parts[5], unmangle(parts[7]), unmangle(parts[8])
    if len(parts) == 9:
        return Endpoint(key, zid, kind, ns, node) if kind == "NN" else None
    if kind == "NN":
        return None
    return Endpoint(key, zid, kind, ns, node, unmangle(parts[9]), ros_type_name(parts[10]),
                    parts[11], parts[12])


class Attachment(NamedTuple):
    """What rmw_zenoh attaches to each publication."""

    sequence: int
    timestamp_ns: int
    gid: bytes

    def encode(self) -> bytes:
        """The attachment's bytes (the layout above)."""
        return struct.pack("<qqB", self.sequence, self.timestamp_ns, len(self.gid)) + self.gid

    @classmethod
    def decode(cls, data: bytes) -> Attachment:
        """Raises ValueError on a short or inconsistent attachment."""
        if len(data) < 17:
            raise ValueError(f"attachment of {len(data)} bytes: needs at least 17")
        seq, ts, n = struct.unpack_from("<qqB", data)
        if len(data) != 17 + n:
            raise ValueError(f"attachment of {len(data)} bytes: its gid length says {17 + n}")
        return cls(seq, ts, bytes(data[17:]))
