"""Each robot publication once, however many routers of ``[ros2] connect`` deliver it: two
real Zenoh routers linked to each other, a robot's publisher on one, the bridge's sessions on
both (each session hears every sample: the routers forward to each other's subscribers)."""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from types import SimpleNamespace
from typing import ClassVar

import pytest
import zenoh

from bus.ros2 import node as ros2_node
from bus.ros2.graph import GraphReader
from bus.ros2.messages import TYPESTORE, decode
from bus.ros2.node import Once, Ros2Node, open_robots_session
from bus.ros2.wire import Attachment, topic_key
from bus.session import free_port, open_session, zenoh_config

INT = "std_msgs/msg/Int64"
MSG = TYPESTORE.types[INT]
TOPIC = "/robot1/odom"
N = 20


def _sample(seq: int, gid: bytes = b"g" * 16, attachment: bool = True) -> zenoh.Sample:
    att = Attachment(seq, 0, gid).encode() if attachment else None
    return SimpleNamespace(attachment=None if att is None else zenoh.ZBytes(att))  # type: ignore[return-value]


def test_a_sequence_seen_is_dropped_a_new_publisher_or_no_attachment_passes() -> None:
    once = Once()
    assert [once.first(_sample(q)) for q in (1, 2, 1, 3, 2)] == [True, True, False, True, False]
    assert once.first(_sample(1, gid=b"h" * 16))  # a restarted node: a new GID
    assert once.first(_sample(1, attachment=False)) and once.first(_sample(1, attachment=False))
    for q in range(4, 4 + 3 * Once.WINDOW):  # the kept window stays bounded
        assert once.first(_sample(q))
    assert not once.first(_sample(5))  # older than the window: counted as seen
    assert len(once._seen[b"g" * 16]) <= 2 * Once.WINDOW + 1


def _seq(sample: zenoh.Sample) -> int:
    assert sample.attachment is not None
    return Attachment.decode(sample.attachment.to_bytes()).sequence


class _Counted(Once):
    """A :class:`Once` that keeps its verdicts: every delivery's sequence, passed or not."""

    verdicts: ClassVar[list[tuple[int, bool]]] = []
    cond = threading.Condition()

    def first(self, sample: zenoh.Sample) -> bool:
        ok = super().first(sample)
        with self.cond:
            _Counted.verdicts.append((_seq(sample), ok))
            self.cond.notify_all()
        return ok


@pytest.fixture
def linked() -> Iterator[tuple[str, str]]:
    """Router A, and router B linked to it."""
    a, b = (f"tcp/127.0.0.1:{free_port()}" for _ in range(2))
    ra = open_session(zenoh_config(mode="router", endpoint=a))
    rb = open_session(zenoh_config(mode="router", endpoint=b,
                                   overrides={"connect/endpoints": [a]}))
    yield a, b
    rb.close()
    ra.close()


@pytest.mark.parametrize("reader", ["subscribe", "listen", "swarm ros2 graph"])
def test_linked_routers_deliver_twice_and_each_publication_is_taken_once(
        linked: tuple[str, str], reader: str, monkeypatch: pytest.MonkeyPatch) -> None:
    a, b = linked
    cond = _Counted.cond
    _Counted.verdicts = []
    monkeypatch.setattr(ros2_node, "Once", _Counted)  # what first_deliveries makes, every reader
    heard: list[list[int]] = [[], []]  # the sequences each session hears, without Once
    taken: list[int] = []  # the sequences the reader handed on

    def on_raw(k: int) -> Callable[[zenoh.Sample], None]:
        def store(sample: zenoh.Sample) -> None:
            with cond:
                heard[k].append(_seq(sample))
                cond.notify_all()
        return store

    def on_taken(seq: int) -> None:
        with cond:
            taken.append(seq)
            cond.notify_all()

    raw = [open_robots_session(e) for e in (a, b)]
    subs = [s.declare_subscriber(topic_key(0, TOPIC, INT), on_raw(k))
            for k, s in enumerate(raw)]
    robot = Ros2Node.open([b], 0, "turtlebot3_node")
    bridge = Ros2Node.open([a, b], 0, "swarm_bridge")
    graph = None
    if reader == "subscribe":
        bridge.subscribe(TOPIC, INT, lambda msg: on_taken(msg.data))
    elif reader == "listen":
        bridge.listen(TOPIC, INT, lambda data, stamp: on_taken(decode(data, INT).data))
    else:
        graph = GraphReader([a, b], 0)
        graph.watch_topic(TOPIC, INT)
    pub = robot.publisher(TOPIC, INT)
    try:
        seq = 0
        with cond:  # until both routes are up: a sample put on B reaches A's session too
            while not (heard[0] and heard[1]) and seq < 200:
                seq += 1
                pub.put(MSG(data=seq))
                cond.wait_for(lambda: heard[0] and heard[1], timeout=0.05)
            assert heard[0] and heard[1], "the linked routers never forwarded"
        counted = range(seq + 1, seq + 1 + N)
        for q in counted:
            pub.put(MSG(data=q))
        with cond:  # every counted sample came on both sessions, and each was judged twice
            assert cond.wait_for(lambda: all(
                q in heard[0] and q in heard[1]
                and sum(v == q for v, _ in _Counted.verdicts) == 2 for q in counted),
                timeout=10)
            verdicts = sorted((q, ok) for q, ok in _Counted.verdicts if q in counted)
            assert verdicts == [(q, ok) for q in counted for ok in (False, True)]
            passed = sum(ok for _, ok in _Counted.verdicts)
        if graph is None:  # handed on once each
            with cond:
                assert cond.wait_for(lambda: len(taken) == passed, timeout=5)
                assert sorted(q for q in taken if q in counted) == list(counted)
        else:  # counted once each: as many arrivals as deliveries passed (appended just after
            for _ in range(50):  # the verdict, on the same Zenoh thread)
                if len(graph.arrivals(TOPIC)) >= passed:
                    break
                with cond:
                    cond.wait(0.1)
            assert len(graph.arrivals(TOPIC)) == passed
    finally:
        if graph is not None:
            graph.close()
        for s in subs:
            s.undeclare()
        for s in raw:
            s.close()
        bridge.close()
        robot.close()
