"""The bridge's ROS 2 node: a client session of each of the robots' routers, publishers that
attach what rmw_zenoh attaches, subscriptions that decode, and each publication taken once.

A :class:`Ros2Node` is one ROS 2 node on a client session of each router in ``[ros2]
connect`` (see :meth:`Ros2Node.open` for why one each): robots on routers of their own that
are not linked (rmw_zenoh's default, an ``rmw_zenohd`` per computer) are all reached, and a
central router is the one endpoint. It declares its graph tokens (:mod:`bus.ros2.wire`), so
``ros2 node list`` / ``ros2 topic list`` on the robots' side show the bridge, its publishers
and its subscriptions. Nothing else of the run is on those sessions. Its callbacks only
decode and store, as every Zenoh callback here.
"""

from __future__ import annotations

import functools
import itertools
import json
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import zenoh
from rosbags.serde import SerdeError

from bus.closing import Closing
from bus.session import SessionError, open_session

from .messages import decode, encode
from .wire import (
    ADMIN_SPACE,
    QOS_BEST_EFFORT,
    QOS_RELIABLE,
    Attachment,
    endpoint_token,
    gid_of,
    node_token,
    topic_key,
)

__all__ = ["Once", "Ros2Node", "Ros2Publisher", "first_deliveries", "open_robots_session",
           "watch_graph"]


class Once:
    """Each publication once, however many of the sessions' routers deliver it: with linked
    routers in ``[ros2] connect`` a sample reaches every session that subscribes. rmw_zenoh
    numbers each publisher's samples (the attachment's sequence, per GID), so a (GID,
    sequence) already seen came by another router. The pairs of the last :attr:`WINDOW`
    sequences of each publisher are kept (a duplicate comes within a few ms; a publisher's
    rate is at most a few hundred Hz); an older sequence counts as seen. A sample without a
    readable attachment passes (it cannot be told apart)."""

    WINDOW = 256

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._seen: dict[bytes, set[int]] = {}
        self._newest: dict[bytes, int] = {}

    def first(self, sample: zenoh.Sample) -> bool:
        """Whether this is the sample's first delivery (called on Zenoh's threads)."""
        if sample.attachment is None:
            return True
        try:
            att = Attachment.decode(sample.attachment.to_bytes())
        except ValueError:
            return True
        with self._lock:
            seen = self._seen.setdefault(att.gid, set())
            newest = max(self._newest.get(att.gid, att.sequence), att.sequence)
            if att.sequence in seen or att.sequence <= newest - self.WINDOW:
                return False
            seen.add(att.sequence)
            self._newest[att.gid] = newest
            if len(seen) > 2 * self.WINDOW:
                self._seen[att.gid] = {q for q in seen if q > newest - self.WINDOW}
            return True


def first_deliveries(on_sample: Callable[[zenoh.Sample], None]
                     ) -> Callable[[zenoh.Sample], None]:
    """``on_sample`` for the first delivery of each publication only (:class:`Once`): the
    callback of a topic's subscribers on every router's session."""
    once = Once()

    def first_only(sample: zenoh.Sample) -> None:
        if once.first(sample):
            on_sample(sample)

    return first_only


@dataclass
class Ros2Publisher:
    """One ROS 2 publisher: CDR payload and rmw_zenoh's attachment on each put."""

    ros_type: str
    _pub: zenoh.Publisher
    _gid: bytes
    _token: zenoh.LivelinessToken
    _seq: itertools.count[int]

    def put(self, msg: Any) -> None:
        """Publish a message of :attr:`ros_type`, numbered and stamped in its attachment."""
        att = Attachment(next(self._seq), time.time_ns(), self._gid)
        self._pub.put(encode(msg, self.ros_type), attachment=att.encode())

    def undeclare(self) -> None:
        """Withdraw its graph token and its publisher."""
        self._token.undeclare()
        self._pub.undeclare()


def open_robots_session(endpoint: str, settings: dict[str, Any] | None = None) -> zenoh.Session:
    """A client session of one of the robots' routers (multicast scouting off, so only that
    router is reached). Raises :class:`bus.session.SessionError`."""
    try:
        conf = zenoh.Config()
        conf.insert_json5("mode", '"client"')
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
        for key, value in (settings or {}).items():
            conf.insert_json5(key, json.dumps(value))
    except (zenoh.ZError, ValueError) as err:
        raise SessionError(f"zenoh config of the robots' router: {err}") from None
    try:
        return open_session(conf)
    except SessionError as err:
        raise SessionError(f"{endpoint}: {err}") from None


def watch_graph(session: zenoh.Session, domain_id: int,
                on_token: Callable[[str, bool], None]) -> zenoh.Subscriber[None]:
    """A liveliness subscriber on ``@ros2_lv/<domain>/**`` with history (the tokens declared
    before it too); ``on_token(key, alive)`` runs on a Zenoh thread: store only."""
    return session.liveliness().declare_subscriber(
        f"{ADMIN_SPACE}/{domain_id}/**",
        lambda s: on_token(str(s.key_expr), s.kind == zenoh.SampleKind.PUT), history=True)


OnRos2 = Callable[[Any], None]
"""A subscription's callback: the decoded message (called on a Zenoh thread: store only)."""
OnRaw = Callable[[bytes, int | None], None]
"""A listener's callback: the CDR bytes and the router's stamp (ns), if any (store only)."""


class Ros2Node(Closing):
    """A ROS 2 node on the robots' router(s): a client session of each router, the node's
    token on every one, each publisher on the one its subscribers are seen on."""

    def __init__(self, sessions: Sequence[zenoh.Session], domain_id: int, name: str,
                 namespace: str = "/") -> None:
        self._sessions, self.domain_id, self.name, self.namespace = (
            list(sessions), domain_id, name, namespace)
        self.zids = [str(s.info.zid()) for s in self._sessions]
        self.node_id = 0
        self._entities = itertools.count(1)
        self._lock = threading.Lock()
        self.malformed = 0
        """Payloads on a subscribed key that were not the topic's CDR (dropped, counted)."""
        self.tokens = [node_token(domain_id, zid, self.node_id, namespace, name)
                       for zid in self.zids]
        self._keep: list[Any] = [s.liveliness().declare_token(t)
                                 for s, t in zip(self._sessions, self.tokens, strict=True)]

    @classmethod
    def open(cls, connect: Sequence[str], domain_id: int, name: str, *,
             settings: dict[str, Any] | None = None) -> Ros2Node:
        """A client session of every router in ``connect``: a client session with several
        routers listed reaches only one of them, and a peer linked to several is not served
        by a router when the robots' nodes (peers too) cannot link to it directly (tried:
        without gossip a router forwards nothing between two peers), so one client each —
        which also keeps robots on unlinked routers apart, as the lab set them up. Raises
        :class:`bus.session.SessionError` naming the router not reached."""
        sessions: list[zenoh.Session] = []
        try:
            for endpoint in connect:
                sessions.append(open_robots_session(endpoint, settings))
        except SessionError:
            for opened in sessions:
                opened.close()
            raise
        return cls(sessions, domain_id, name)

    def watch_graph(self, on_token: Callable[..., None]) -> None:
        """Every rmw_zenoh token of the domain on every router: ``on_token(key, alive,
        router=k)``, ``k`` the index of the router's endpoint (a Zenoh thread: store
        only)."""
        for k, session in enumerate(self._sessions):
            self._keep.append(watch_graph(session, self.domain_id,
                                          functools.partial(on_token, router=k)))

    def _token(self, kind: str, topic: str, ros_type: str, qos: str, via: int) -> str:
        token = endpoint_token(kind, self.domain_id, self.zids[via], self.node_id,
                               next(self._entities), self.namespace, self.name, topic,
                               ros_type, qos)
        self.tokens.append(token)
        return token

    def publisher(self, topic: str, ros_type: str, qos: str = QOS_RELIABLE,
                  via: int = 0) -> Ros2Publisher:
        """A publisher on the session of router ``via``."""
        session = self._sessions[via]
        token = self._token("MP", topic, ros_type, qos, via)
        pub = session.declare_publisher(topic_key(self.domain_id, topic, ros_type))
        return Ros2Publisher(ros_type, pub, gid_of(token),
                             session.liveliness().declare_token(token), itertools.count(1))

    def subscribe(self, topic: str, ros_type: str, on_message: OnRos2,
                  qos: str = QOS_BEST_EFFORT) -> None:
        """Decode each sample of the topic, from any router (once: :class:`Once`), and hand
        it on; a malformed one is counted."""

        def on_sample(sample: zenoh.Sample) -> None:
            try:
                msg = decode(sample.payload.to_bytes(), ros_type)
            except SerdeError:
                with self._lock:
                    self.malformed += 1
                return
            on_message(msg)

        key, first_only = topic_key(self.domain_id, topic, ros_type), first_deliveries(on_sample)
        for via, session in enumerate(self._sessions):  # wherever the publisher is
            token = self._token("MS", topic, ros_type, qos, via)
            self._keep += [session.declare_subscriber(key, first_only),
                           session.liveliness().declare_token(token)]

    # -- the recorder's listener: what passes on the robots' router, as it is --------------

    def listen(self, topic: str, ros_type: str, on_raw: OnRaw) -> None:
        """Every sample of the topic as its CDR bytes, undecoded, with the robots' router's
        stamp of it (ns since the Unix epoch; None without one), from every router. No graph
        token: a recording of what passes (the robots' poses, the bridge's commands), not a
        subscription. Each publication once (:class:`Once`)."""

        def on_sample(sample: zenoh.Sample) -> None:
            ts = sample.timestamp
            on_raw(sample.payload.to_bytes(),
                   None if ts is None else ts.get_time_as_ntp64().as_nanos())

        key = topic_key(self.domain_id, topic, ros_type)
        first_only = first_deliveries(on_sample)
        self._keep += [session.declare_subscriber(key, first_only) for session in self._sessions]

    def close(self) -> None:
        """Close every router's session (its tokens go with it)."""
        for session in self._sessions:
            session.close()
