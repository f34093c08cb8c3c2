"""``swarm up``'s own session on the run: progress, events, membership, as an observer sees
them (its clock for the progress bar, every role's events for the report, the liveliness
tokens for who is live and who left)."""

from __future__ import annotations

import threading

from bus.link import Link
from swarm.wire.codec import decode
from swarm.wire.keys import Keys
from swarm.wire.messages import Event, MessageError, WorldClock

from .secrets import LAUNCHER

__all__ = ["Observer"]


class Observer:
    """The launcher's own subscriptions: progress, events, membership."""

    def __init__(self, link: Link, keys: Keys) -> None:
        self.keys = keys
        self.tick = -1
        """The latest tick of the world's clock heard (-1: none yet)."""
        self.final = threading.Event()
        """Set on the world's final clock: the run is over."""
        self.events: list[Event] = []
        self.alive: set[str] = set()
        self.left: set[str] = set()
        """Tokens that went while the run went (before its final clock), and have not come back."""
        self.lock = threading.Lock()
        self._subs = [
            link.subscribe(keys.clock, self._on_clock),
            link.subscribe(keys.all_events, self._on_event),
            link.watch_tokens(keys.alive_all(), self._on_alive),
        ]

    def _on_clock(self, key: str, payload: bytes) -> None:
        try:
            m = decode(WorldClock, payload, key)
        except MessageError:
            return
        self.tick = max(self.tick, m.tick)
        if m.final:
            self.final.set()

    def _on_event(self, key: str, payload: bytes) -> None:
        try:
            e = decode(Event, payload, key)
        except MessageError:
            return
        with self.lock:
            self.events.append(e)

    def announce(self, link: Link) -> None:
        """The launcher's token: a clock that waits for it starts only once this hears all."""
        self._subs.append(link.declare_token(self.keys.alive(*LAUNCHER)))

    def _on_alive(self, key: str, alive: bool) -> None:
        with self.lock:
            if alive:
                self.alive.add(key)
                self.left.discard(key)
            else:
                self.alive.discard(key)
                if not self.final.is_set():
                    self.left.add(key)
