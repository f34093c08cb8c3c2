"""An in-process stand-in for Zenoh, to test a role's per-tick logic without sessions.

A :class:`LoopbackBus` delivers every put to the matching subscribers at once, on the
putting thread, and liveliness tokens to their watchers (key expressions matched by Zenoh's
own :class:`zenoh.KeyExpr`, which needs no session). Each role gets a :class:`LoopbackLink`
on it, so a real :class:`~bus.role.Role` — decoding, validation, malformed reports —
runs over it unchanged (the idea of dora's testing node, for this project's seam)::

    bus = LoopbackBus()
    role = Role("agent", 1, cfg, Keys("t"), bus.link("agent-1"))

Delivery is synchronous and in put order; there is no routing delay, no loss, no router.
"""

from __future__ import annotations

import itertools
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

import zenoh

from .link import OnBytes, OnStamped, OnToken, Subscription, await_tokens

__all__ = ["LoopbackBus", "LoopbackLink"]


@dataclass
class _Decl:
    """A subscriber or watcher; undeclaring removes it from the bus."""

    bus: LoopbackBus
    table: dict[int, tuple[zenoh.KeyExpr, Callable[..., None]]]
    handle: int

    def undeclare(self) -> None:
        with self.bus.lock:
            self.table.pop(self.handle, None)


@dataclass
class _Token:
    bus: LoopbackBus
    key: str

    def undeclare(self) -> None:
        self.bus.withdraw(self.key)


@dataclass
class _Publisher:
    bus: LoopbackBus
    key: str

    def put(self, payload: bytes) -> None:
        self.bus.put(self.key, payload)

    def undeclare(self) -> None:
        pass


@dataclass
class LoopbackBus:
    """An in-process bus: every put delivered synchronously to the matching subscribers, tokens to
    the matching watchers."""
    lock: threading.RLock = field(default_factory=threading.RLock)
    changed: threading.Condition = field(init=False)
    subs: dict[int, tuple[zenoh.KeyExpr, Callable[..., None]]] = field(default_factory=dict)
    watchers: dict[int, tuple[zenoh.KeyExpr, Callable[..., None]]] = field(default_factory=dict)
    tokens: list[str] = field(default_factory=list)
    puts: list[tuple[str, bytes]] = field(default_factory=list)
    """Every put so far, in order (what a test inspects)."""
    _ids: itertools.count[int] = field(default_factory=itertools.count)

    def __post_init__(self) -> None:
        self.changed = threading.Condition(self.lock)

    def expect(self, key: str, *, after: int = 0, timeout: float = 10.0) -> tuple[int, bytes]:
        """The first put on a key matching ``key`` at index ``after`` or later: (index,
        payload), waiting up to ``timeout`` s for it; AssertionError if none comes."""
        expr = zenoh.KeyExpr(key)

        def found() -> tuple[int, bytes] | None:
            for n in range(after, len(self.puts)):
                k, payload = self.puts[n]
                if expr.intersects(zenoh.KeyExpr(k)):
                    return n, payload
            return None

        with self.changed:
            if not self.changed.wait_for(lambda: found() is not None, timeout):
                raise AssertionError(f"no put on {key} within {timeout:g} s")
            hit = found()
            assert hit is not None
            return hit

    def link(self, zid: str = "loopback") -> LoopbackLink:
        """A transport on this bus, as a role's session would be."""
        return LoopbackLink(self, zid)

    def _declare(self, table: dict[int, tuple[zenoh.KeyExpr, Callable[..., None]]], key: str,
                 cb: Callable[..., None]) -> _Decl:
        with self.lock:
            handle = next(self._ids)
            table[handle] = (zenoh.KeyExpr(key), cb)
        return _Decl(self, table, handle)

    def _matching(self, table: dict[int, tuple[zenoh.KeyExpr, Callable[..., None]]],
                  key: str) -> list[Callable[..., None]]:
        ke = zenoh.KeyExpr(key)
        with self.lock:
            return [cb for expr, cb in table.values() if expr.intersects(ke)]

    def put(self, key: str, payload: bytes) -> None:
        """Deliver ``payload`` on ``key`` to every matching subscriber now (and keep it in
        :attr:`puts`)."""
        with self.lock:
            self.puts.append((key, payload))
            self.changed.notify_all()
        for cb in self._matching(self.subs, key):
            cb(key, payload)

    def declare(self, key: str) -> None:
        """A liveliness token appears on ``key``."""
        with self.lock:
            self.tokens.append(key)
        for cb in self._matching(self.watchers, key):
            cb(key, True)

    def withdraw(self, key: str) -> None:
        """The token on ``key`` goes (its watchers told when the last one does)."""
        with self.lock:
            self.tokens.remove(key)
            gone = key not in self.tokens
        if gone:  # as in Zenoh: no DELETE while another declaration holds the key
            for cb in self._matching(self.watchers, key):
                cb(key, False)


@dataclass
class LoopbackLink:
    """A :class:`bus.link.Transport` on a :class:`LoopbackBus`."""

    bus: LoopbackBus
    zid: str = "loopback"

    def publisher(self, key: str, *, block: bool) -> _Publisher:
        """A publisher putting on the bus (never blocks, never drops)."""
        return _Publisher(self.bus, key)

    def subscribe(self, key: str, on_bytes: OnBytes) -> Subscription:
        """``on_bytes(key, payload)`` for every put on a matching key."""
        return self.bus._declare(self.bus.subs, key, on_bytes)

    def subscribe_stamped(self, key: str, on_stamped: OnStamped) -> Subscription:
        """No router on a loopback bus: no stamp."""
        return self.subscribe(key, lambda k, b: on_stamped(k, b, None))

    def declare_token(self, key: str) -> Subscription:
        """A liveliness token on the bus."""
        self.bus.declare(key)
        return _Token(self.bus, key)

    def watch_tokens(self, key: str, on_token: OnToken, *, history: bool = True
                     ) -> Subscription:
        """``on_token(key, alive)`` as matching tokens come and go (``history``: those there now
        too)."""
        decl = self.bus._declare(self.bus.watchers, key, on_token)
        if history:
            expr = zenoh.KeyExpr(key)
            with self.bus.lock:
                alive = sorted({t for t in self.bus.tokens if expr.intersects(zenoh.KeyExpr(t))})
            for token in alive:
                on_token(token, True)
        return decl

    def await_tokens(self, key: str, want: Callable[[set[str]], bool], timeout: float,
                     cancelled: Callable[[], bool] = lambda: False) -> bool:
        """Block until ``want(alive tokens)``; False on timeout or when ``cancelled()``."""
        return await_tokens(self, key, want, timeout, cancelled)

    def close(self) -> None:
        """Nothing to close in process."""
        pass
