"""A role's Zenoh session: :class:`Link`, and the :class:`Transport` a Role runs on.

A :class:`Link` publishes and subscribes payload bytes on keys (each publisher blocking or
dropping when congested, as its caller asks), declares and watches liveliness tokens, and
waits for a set of tokens. :class:`bus.role.Role` builds on it (typed, validated messages,
and the config's faults, :mod:`bus.faults`, injected at its publishers and subscriptions);
tools that move raw payloads (``swarm replay``, the launcher) use it directly. Its session's
config (endpoints, authentication, TLS, the router's access rules) comes from
:mod:`bus.session` and :mod:`bus.access`. Zenoh's API is called here, in :mod:`bus.session`
(configs, opening), :mod:`bus.ros2.node` (the robots' router) and :mod:`bus.testing` (its key
expressions, for the loopback bus), and nowhere outside ``bus`` (import-linter).

Zenoh callbacks run on Zenoh's threads: the callbacks given here must only decode and store
(the Zenoh docs forbid calling Zenoh or blocking inside one).
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import zenoh

from .closing import Closing
from .session import open_session, zenoh_config

__all__ = ["Link", "OnBytes", "OnStamped", "OnToken", "RawPublisher", "Subscription",
           "Transport"]

OnBytes = Callable[[str, bytes], None]
"""A data callback: (full key, payload)."""
OnStamped = Callable[[str, bytes, int | None], None]
"""A data callback with the sample's timestamp: (full key, payload, ns since the Unix epoch
or None). Zenoh routers stamp every sample they route that has no stamp yet (their
``timestamping`` is on by default; clients' and peers' is off), so it is when the run's
router took the message in, on the router's clock: one clock for every message of a
one-router run, free of the receiver's own scheduling delays. (A ``[zenoh]`` table that
turns timestamping on for the roles' sessions makes each publisher stamp with its own
clock instead.)"""
OnToken = Callable[[str, bool], None]
"""A liveliness callback: (full token key, alive)."""


class Subscription(Protocol):
    """Anything declared on a link that can be withdrawn: subscriber, token."""

    def undeclare(self) -> None:
        """Withdraw it from the network."""


class RawPublisher(Protocol):
    """Puts payload bytes on one key."""

    def put(self, payload: bytes) -> None:
        """Put one payload."""

    def undeclare(self) -> None:
        """Withdraw the publisher."""


class Transport(Protocol):
    """What a :class:`~bus.role.Role` needs of a link: :class:`Link` over Zenoh, or
    :class:`bus.testing.LoopbackLink` in one process for tests."""

    @property
    def zid(self) -> str:
        """The session's Zenoh id."""

    def publisher(self, key: str, *, block: bool) -> RawPublisher:
        """A publisher on ``key`` (``block``: wait on a full queue rather than drop)."""

    def subscribe(self, key: str, on_bytes: OnBytes) -> Subscription:
        """``on_bytes(key, payload)`` for every sample on ``key``."""

    def subscribe_stamped(self, key: str, on_stamped: OnStamped) -> Subscription:
        """As :meth:`subscribe`, with the router's timestamp of each sample."""

    def declare_token(self, key: str) -> Subscription:
        """A liveliness token on ``key``."""

    def watch_tokens(self, key: str, on_token: OnToken, *, history: bool = True
                     ) -> Subscription:
        """``on_token(key, alive)`` as tokens under ``key`` come and go (``history``: those alive
        now too)."""

    def await_tokens(self, key: str, want: Callable[[set[str]], bool], timeout: float,
                     cancelled: Callable[[], bool] = ...) -> bool:
        """Block until ``want(alive tokens)``; False on timeout or when ``cancelled()``."""

    def close(self) -> None:
        """Close the session."""


class Link(Closing):
    """An open Zenoh session (a client of the run's router, or the router itself)."""

    def __init__(self, session: zenoh.Session) -> None:
        self._session = session

    @classmethod
    def open(cls, *, mode: str, endpoint: str, overrides: dict[str, Any] | None = None,
             config_file: str | Path | None = None) -> Link:
        """Raises :class:`bus.session.SessionError` when Zenoh cannot be configured or reached."""
        return cls(open_session(zenoh_config(mode=mode, endpoint=endpoint, overrides=overrides,
                                             config_file=config_file)))

    @property
    def zid(self) -> str:
        """This session's Zenoh id (the router's admin space names subscribers by it)."""
        return str(self._session.info.zid())

    def publisher(self, key: str, *, block: bool) -> RawPublisher:
        """``block``: a full queue makes ``put`` wait (nothing is dropped) rather than drop.
        Zenoh's own publisher, unwrapped: its ``put`` is on every message's path."""
        cc = zenoh.CongestionControl.BLOCK if block else zenoh.CongestionControl.DROP
        return self._session.declare_publisher(key, congestion_control=cc)

    def subscribe(self, key: str, on_bytes: OnBytes) -> Subscription:
        """``on_bytes(key, payload)`` for every sample on ``key``, on Zenoh's callback thread."""
        def on_sample(sample: zenoh.Sample) -> None:
            on_bytes(str(sample.key_expr), sample.payload.to_bytes())

        return self._session.declare_subscriber(key, on_sample)

    def subscribe_stamped(self, key: str, on_stamped: OnStamped) -> Subscription:
        """As :meth:`subscribe`, with the router's timestamp of each sample (ns, None if
        unstamped)."""
        def on_sample(sample: zenoh.Sample) -> None:
            ts = sample.timestamp
            on_stamped(str(sample.key_expr), sample.payload.to_bytes(),
                       None if ts is None else ts.get_time_as_ntp64().as_nanos())

        return self._session.declare_subscriber(key, on_sample)

    def declare_token(self, key: str) -> Subscription:
        """A liveliness token on ``key``, until undeclared."""
        return self._session.liveliness().declare_token(key)

    def watch_tokens(self, key: str, on_token: OnToken, *, history: bool = True) -> Subscription:
        """Tokens under ``key`` appearing (True) and going away (False); with ``history``,
        the tokens alive now are reported first."""

        def on_sample(sample: zenoh.Sample) -> None:
            on_token(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)

        return self._session.liveliness().declare_subscriber(key, on_sample, history=history)

    def await_tokens(self, key: str, want: Callable[[set[str]], bool], timeout: float,
                     cancelled: Callable[[], bool] = lambda: False) -> bool:
        """Block until ``want(alive tokens under key)`` holds; False on timeout or once
        ``cancelled()`` is true (checked every 0.2 s)."""
        return await_tokens(self, key, want, timeout, cancelled)

    def close(self) -> None:
        """Close the session. Zenoh's close waits for every link's peer; one that does not
        answer in time (a member paused by SIGSTOP past the run's end) makes it time out:
        the role's work is done by then, so that is one warning line, not a failure."""
        try:
            self._session.close()
        except zenoh.ZError as err:
            print(f"warning: the Zenoh session did not close cleanly ({str(err).split(' at ')[0]}"
                  "): a member did not answer; the session's work was done", file=sys.stderr,
                  flush=True)


def await_tokens(link: Transport, key: str, want: Callable[[set[str]], bool], timeout: float,
                 cancelled: Callable[[], bool]) -> bool:
    """:meth:`Link.await_tokens` on any transport (the one liveliness wait)."""
    alive: set[str] = set()
    lock = threading.Lock()
    ready = threading.Event()

    def on_token(token: str, up: bool) -> None:
        with lock:
            if up:
                alive.add(token)
            else:
                alive.discard(token)
            if want(alive):
                ready.set()

    sub = link.watch_tokens(key, on_token)
    try:
        deadline = time.monotonic() + timeout
        while not ready.wait(0.2):
            if cancelled() or time.monotonic() > deadline:
                return False
        return True
    finally:
        sub.undeclare()
