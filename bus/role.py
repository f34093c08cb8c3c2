"""What a role process talks through: typed, validated messages on the run's keys.

A :class:`Role` is the one seam between a role's logic and Zenoh. ``subscribe`` decodes every
payload with :mod:`swarm.codec` (which refuses non-finite and out-of-range numbers), checks
it against its key and the run (the id a key names is the id in the message, and one of the
run's robots or leaders; no tick beyond the run's last) and hands the callback only messages
that passed; everything else is counted and kept for :meth:`Role.report_malformed`, which
the role's loop calls to publish it as ``malformed`` events (a callback must not publish).
``publisher`` encodes; on the tick path it blocks in lockstep rather than drop a sample (a
drop would be a missed deadline) and drops in realtime, where only the latest value matters.

A role stops cleanly on SIGINT or SIGTERM (``Role.stopping`` is set; loops check it), and
on Linux gets its death signal when the process that started it dies
(``PR_SET_PDEATHSIG``), so no role outlives a killed launcher.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass
from types import FrameType
from typing import Generic, TypeVar

from swarm import codec
from swarm.config import Config, Mode
from swarm.keys import Key, Keys, Kind, parse
from swarm.messages import NO_PEER, Event, EventKind, Message, MessageError

from .access import client_auth, read_credentials, tls_client
from .faults import Faults
from .link import Link, RawPublisher, Subscription, Transport
from .session import connect_retry, read_settings

__all__ = ["Publisher", "Role", "RoleArgs", "die_with_parent"]

_PR_SET_PDEATHSIG = 1

M = TypeVar("M", bound=Message)


def die_with_parent(parent_pid: int, sig: signal.Signals = signal.SIGKILL) -> None:
    """Ask the kernel for ``sig`` when the parent dies; if it already has, send it now.

    SIGKILL for the tick-path roles: once the router (the world's session) is gone, a lockstep
    put may block inside Zenoh for good, where no Python signal handler can run. The
    recorder, which only receives, asks for SIGTERM so that it still finishes its file.
    """
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, sig)
    if os.getppid() != parent_pid:
        os.kill(os.getpid(), sig)


@dataclass(frozen=True)
class RoleArgs:
    """Where a role process finds its run (the arguments every role takes)."""

    endpoint: str
    run_id: str
    zenoh_config_file: str | None = None
    credentials: str | None = None
    """This role's user and password for the run's router (a 0600 file, bus.access)."""
    certs: str | None = None
    """The run's certificates directory: mutual TLS, this role by its own certificate."""
    router: str | None = None
    """Be the run's router, listening on ``endpoint``, with the Zenoh settings in this JSON
    file (who may connect, the access rules: written by ``swarm up``)."""
    connect_timeout: float = 0.0
    """Keep trying to reach the router for this long (0: fail at once)."""
    parent_pid: int | None = None
    death_signal: signal.Signals = signal.SIGKILL


@dataclass
class Publisher(Generic[M]):
    """Puts messages of one type on one key (through ``gate``, where faults are injected)."""

    _raw: RawPublisher
    _gate: Callable[[Message], bool] | None = None

    def put(self, msg: M) -> None:
        if self._gate is None or self._gate(msg):
            self._raw.put(codec.encode(msg))

    def undeclare(self) -> None:
        self._raw.undeclare()


_ROBOT_KEYED = frozenset({Kind.STATE, Kind.CMD, Kind.POSE, Kind.STATUS})
_ID_KEYED = _ROBOT_KEYED | {Kind.REF}


class Role:
    """An opened role: call :meth:`close` (or use ``with``) when done."""

    def __init__(self, name: str, rid: int, cfg: Config, keys: Keys, link: Transport) -> None:
        self.name, self.id, self.cfg, self.keys, self.link = name, rid, cfg, keys, link
        self.stopping = threading.Event()
        self.stopped_by: str | None = None
        """The signal that set ``stopping`` (SIGINT, SIGTERM), if one did."""
        self.malformed = 0
        """Payloads refused by :meth:`subscribe` so far."""
        self._bad: list[str] = []
        self._bad_lock = threading.Lock()
        self.faults = Faults(cfg, name, rid)
        """The config's faults this role injects (drop, delay, partition)."""
        self._robots = frozenset(cfg.robot_ids)
        self._last_tick = cfg.steps
        self._leaders = frozenset(lv.id for lv in cfg.leaders)
        self._events: Publisher[Event] = self.publisher(keys.event(name, rid), tick_path=False)
        self._token: Subscription | None = None

    @classmethod
    def open(cls, name: str, rid: int, cfg: Config, args: RoleArgs) -> Role:
        """Raises :class:`bus.session.SessionError` when the run cannot be reached and
        :class:`bus.access.AccessError` when the credentials cannot be read."""
        if args.parent_pid is not None:
            die_with_parent(args.parent_pid, args.death_signal)
        if args.router is not None:
            link = Link.open(mode="router", endpoint=args.endpoint,
                             overrides=read_settings(args.router) | cfg.zenoh,
                             config_file=args.zenoh_config_file)
        else:
            auth: dict[str, object] = connect_retry(args.connect_timeout)
            if args.credentials is not None:
                auth |= client_auth(read_credentials(args.credentials))
            if args.certs is not None:
                auth |= tls_client(args.certs, (name, rid))
            link = Link.open(mode="client", endpoint=args.endpoint, overrides=auth | cfg.zenoh,
                             config_file=args.zenoh_config_file)
        role = cls(name, rid, cfg, Keys(args.run_id), link)

        def on_signal(signum: int, frame: FrameType | None) -> None:
            # A second signal would run this handler inside the first one, and block for
            # good on the lock Event.set holds: block both before touching it (stopping is
            # for good; SIGKILL still ends the process).
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
            if role.stopping.is_set():
                return
            role.stopped_by = role.stopped_by or signal.Signals(signum).name
            role.stopping.set()

        signal.signal(signal.SIGINT, on_signal)
        signal.signal(signal.SIGTERM, on_signal)
        return role

    # -- receiving --------------------------------------------------------------------------

    def _refuse(self, why: str) -> None:
        with self._bad_lock:
            self.malformed += 1
            self._bad.append(why)

    def _mismatch(self, key: Key | None, msg: Message) -> str | None:
        """Why ``msg`` does not belong on ``key`` in this run, or None."""
        tick = getattr(msg, "tick", None)
        if tick is not None and tick > self._last_tick:
            return f"tick {tick} is beyond the run's last ({self._last_tick})"
        if key is None or key.id is None or key.kind not in _ID_KEYED:
            return None
        known = self._leaders if key.kind is Kind.REF else self._robots
        mid = getattr(msg, "id", None)
        if mid != key.id:
            return f"{type(msg).__name__} of id {mid} on the key of id {key.id}"
        if mid not in known:
            return f"id {mid} is not in the run's config"
        return None

    def subscribe(self, key: str, model: type[M], on_message: Callable[[M], None]
                  ) -> Subscription:
        """``on_message(msg)`` for every payload on ``key`` that is a valid ``model``."""

        def on_bytes(full_key: str, payload: bytes) -> None:
            topic = self.keys.topic(full_key)
            try:
                msg = codec.decode(model, payload, topic)
            except MessageError as err:
                return self._refuse(str(err))
            parsed = parse(topic)
            why = self._mismatch(parsed, msg)
            if why is not None:
                return self._refuse(f"{topic}: {why}")
            if self.faults:
                self.faults.saw(getattr(msg, "t", 0.0))
                if self.faults.blocks(parsed):
                    return None
            on_message(msg)

        return self.link.subscribe(key, on_bytes)

    def watch(self, role: str, on_change: Callable[[int, bool], None]) -> Subscription:
        """``on_change(id, alive)`` as the liveliness tokens of ``role`` come and go."""

        def on_token(token: str, alive: bool) -> None:
            key = self.keys.parse(token)
            if key is not None and key.id is not None:
                on_change(key.id, alive)

        return self.link.watch_tokens(self.keys.alive_all(role), on_token)

    def await_members(self, tokens: set[str], timeout: float) -> bool:
        """Block until every token in ``tokens`` is alive (False on timeout or stop)."""
        return self.link.await_tokens(self.keys.alive_all(), tokens.issubset, timeout,
                                      self.stopping.is_set)

    def report_malformed(self, tick: int, t: float) -> None:
        """Publish a ``malformed`` event for each payload refused since the last call."""
        with self._bad_lock:
            bad, self._bad = self._bad, []
        for why in bad:
            self.event(EventKind.MALFORMED, tick, t, detail=why)

    # -- sending ----------------------------------------------------------------------------

    def publisher(self, key: str, *, tick_path: bool = True) -> Publisher[M]:
        """A publisher; on the tick path it blocks in lockstep and drops in realtime."""
        block = tick_path and self.cfg.run.mode is Mode.LOCKSTEP
        raw = self.link.publisher(key, block=block)
        if not self.faults:
            return Publisher(raw)
        parsed = self.keys.parse(key)
        kind = None if parsed is None else parsed.kind

        def gate(msg: Message) -> bool:
            self.faults.saw(getattr(msg, "t", 0.0))
            for detail in self.faults.transitions():
                now = self.faults.now
                self.event(EventKind.FAULT, round(now / self.cfg.run.dt), now, detail=detail)
            return self.faults.on_publish(kind)

        return Publisher(raw, gate)

    def announce(self) -> None:
        """Declare the liveliness token: call once everything this role listens to is declared."""
        self._token = self.link.declare_token(self.keys.alive(self.name, self.id))

    def event(self, kind: EventKind, tick: int, t: float, peer: int = NO_PEER,
              detail: str = "") -> None:
        self._events.put(Event(role=self.name, id=self.id, tick=tick, t=t, kind=kind,
                               peer=peer, detail=detail))

    def close(self) -> None:
        if self._token is not None:
            self._token.undeclare()
        self.link.close()

    def __enter__(self) -> Role:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
