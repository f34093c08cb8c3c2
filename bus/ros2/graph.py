"""The robots' ROS 2 graph as rmw_zenoh publishes it: the liveliness tokens alive now, watched.

A :class:`Graph` holds the tokens (:func:`bus.ros2.wire.parse_token`: the grammar is there)
alive now on the bridge's sessions (a liveliness subscriber with history: the ones declared
before it too), and the changes since they were last taken; it answers what ``ros2 node
list`` and ``ros2 topic info -v`` would. Its callback only parses and stores.
:class:`GraphReader` reads it without declaring anything (``swarm ros2 graph``).
"""

from __future__ import annotations

import functools
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import zenoh

from bus.session import SessionError

from .node import first_deliveries, open_robots_session, watch_graph
from .wire import Endpoint, parse_token, topic_key

__all__ = ["Change", "Graph", "GraphReader"]


class Change(NamedTuple):
    """A token come (``alive``) or gone, with when it was seen (monotonic s)."""

    at: float
    alive: bool
    entity: Endpoint


class Graph:
    """The graph on one session: the entities alive now, and their comings and goings."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self.clock = clock
        self.lock = threading.Lock()
        self.changed = threading.Condition(self.lock)
        self._alive: dict[str, Endpoint] = {}
        self._where: dict[str, set[int]] = {}
        """The routers (endpoint indices) each token alive now is seen on."""
        self._changes: list[Change] = []

    def on_token(self, key: str, alive: bool, router: int = 0) -> None:
        """The liveliness subscribers' callback (parse, store). A token seen on several
        routers (linked ones) is alive until it is gone from every one."""
        entity = parse_token(key)
        if entity is None:
            return
        with self.lock:
            where = self._where.get(key, set())
            was = bool(where)
            if alive:
                where.add(router)
            else:
                where.discard(router)
            if bool(where) == was:  # still alive elsewhere, or a goodbye of a token not seen
                return
            if where:
                self._alive[key], self._where[key] = entity, where
            else:
                del self._alive[key], self._where[key]
            self._changes.append(Change(self.clock(), alive, entity))
            self.changed.notify_all()

    def routers_of(self, entity: Endpoint) -> set[int]:
        """The routers an entity alive now is seen on."""
        with self.lock:
            return set(self._where.get(entity.token, ()))

    def entities(self) -> list[Endpoint]:
        """Every entity alive now, by token."""
        with self.lock:
            return sorted(self._alive.values(), key=lambda e: e.token)

    def endpoints(self, kind: str, topic: str) -> list[Endpoint]:
        """The publishers (``MP``) or subscriptions (``MS``) of a topic alive now."""
        return [e for e in self.entities() if e.kind == kind and e.topic == topic]

    def nodes(self) -> list[Endpoint]:
        """The nodes alive now."""
        return [e for e in self.entities() if e.kind == "NN"]

    def take_changes(self) -> list[Change]:
        """The comings and goings since the last call."""
        with self.lock:
            out, self._changes = self._changes, []
        return out

    def wait(self, until: Callable[[], bool], timeout: float,
             cancelled: Callable[[], bool] = lambda: False) -> bool:
        """Until ``until()`` holds (checked at each change and every 0.2 s), at most
        ``timeout`` s; whether it held."""
        end = self.clock() + timeout
        while True:
            if until():
                return True
            left = end - self.clock()
            if left <= 0 or cancelled():
                return False
            with self.lock:
                self.changed.wait(min(left, 0.2))



class GraphReader:
    """The robots' graph and the arrivals on chosen topics, read on a client session of each
    router without declaring anything there (a pre-flight check leaves no trace in the
    graph it reads): what ``swarm ros2 graph`` shows."""

    def __init__(self, connect: Sequence[str], domain_id: int,
                 settings: dict[str, Any] | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        """Raises :class:`bus.session.SessionError` naming a router not reached."""
        self.domain_id, self.clock = domain_id, clock
        self.graph = Graph(clock)
        self._sessions: list[zenoh.Session] = []
        try:
            for endpoint in connect:
                self._sessions.append(open_robots_session(endpoint, settings))
        except SessionError:
            self.close()
            raise
        self._lock = threading.Lock()
        self._arrivals: dict[str, list[float]] = {}
        self._keep: list[Any] = [
            watch_graph(session, domain_id, functools.partial(self.graph.on_token, router=k))
            for k, session in enumerate(self._sessions)]

    def watch_topic(self, topic: str, ros_type: str) -> None:
        """Count the samples on a topic (its key of this type and hash), from any router, each
        publication once (:func:`bus.ros2.node.first_deliveries`)."""
        self._arrivals.setdefault(topic, [])

        def arrived(_: zenoh.Sample) -> None:
            with self._lock:
                self._arrivals[topic].append(self.clock())

        key, first_only = topic_key(self.domain_id, topic, ros_type), first_deliveries(arrived)
        self._keep += [s.declare_subscriber(key, first_only) for s in self._sessions]

    def arrivals(self, topic: str) -> list[float]:
        """When each sample of a watched topic arrived (monotonic s)."""
        with self._lock:
            return list(self._arrivals.get(topic, []))

    def close(self) -> None:
        """Close its sessions."""
        for session in self._sessions:
            session.close()
