"""What a role process talks through: typed, validated messages on the run's keys.

A :class:`Role` is the one seam between a role's logic and Zenoh. ``subscribe`` decodes every
payload with :mod:`swarm.wire.codec` (which refuses non-finite and out-of-range numbers), checks
it against its key and the run (the id a key names is the id in the message, and one of the
run's robots or leaders; no tick beyond the run's last) and hands the callback only messages
that passed; everything else is counted by key and reason (:attr:`Role.refusals`) and kept
for :meth:`Role.report_malformed`, which the role's loop calls to publish it as ``malformed``
events (a callback must not publish). ``subscribe_raw`` is the same subscription for a role
that keeps the payloads themselves (the recorder, the live view): the same checks, one
function (:meth:`Role.admit`), and the same fault gates, with the raw bytes beside the
message, and the refused payloads handed on with the reason (the log keeps them) instead of
queued as events. ``watch_tokens`` is the liveliness of every member, by token.
``publisher`` encodes; on the tick path it blocks in lockstep rather than drop a sample (a
drop would be a missed deadline) and drops in realtime, where only the latest value matters.

A role stops cleanly on SIGINT or SIGTERM (``Role.stopping`` is set; loops check it), and
on Linux gets its death signal when the process that started it dies
(``PR_SET_PDEATHSIG``), so no role outlives a killed launcher (:mod:`bus.process`).
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from typing import IO, Generic, TypeVar

from swarm.config.model import Config, Mode
from swarm.wire import codec
from swarm.wire.keys import ROUTES, Key, Keys, Names, model_for, parse
from swarm.wire.messages import NO_PEER, Event, EventKind, Message, MessageError

from .access import client_auth, read_credentials, tls_client
from .closing import Closing
from .cmdline import RoleArgs
from .faults import Faults
from .link import Link, RawPublisher, Subscription, Transport
from .process import die_with_parent, stop_on_signals
from .session import connect_retry, read_settings

__all__ = ["OnRaw", "Publisher", "Refusal", "Role"]

M = TypeVar("M", bound=Message)


@dataclass
class Publisher(Generic[M]):
    """Puts messages of one type on one key (through ``gate``, where faults are injected)."""

    _raw: RawPublisher
    _gate: Callable[[Message], bool] | None = None

    def put(self, msg: M) -> None:
        """Encode ``msg`` and put it, unless a fault drops it."""
        if self._gate is None or self._gate(msg):
            self._raw.put(codec.encode(msg))

    def undeclare(self) -> None:
        """Withdraw the publisher."""
        self._raw.undeclare()


_NAMES = {r.kind: r.names for r in ROUTES if r.names in (Names.ROBOT, Names.LEADER)}
"""The topics whose key names a robot or a leader (the message must name the same)."""

REFUSALS_EVERY = 1.0
"""Seconds between two reports of refusals at most (:meth:`Role.log_refusals`)."""
_REFUSAL_LINES = 8
"""(key, reason) lines per report at most; the rest is one line of totals."""


class Refusal(StrEnum):
    """Why a payload on a key was refused: what :attr:`Role.refusals` counts by."""

    UNDECODABLE = "not the key's message"
    """Not the message the key's shape promises (bad JSON, fields, types, NaN, range)."""
    WRONG_ID = "wrong id for its key"
    """The message names another id than its key does (robot 2's key, a pose of id 3)."""
    UNKNOWN_ID = "id not in the run"
    """An id that is none of the config's robots or leaders."""
    PAST_END = "tick past the run's end"
    """A tick beyond the run's last."""


class _Since:
    """One report's worth of refusals: those counted since the last report, at most one
    report every :data:`REFUSALS_EVERY` seconds (a flood is a few lines a second)."""

    def __init__(self) -> None:
        self._seen: Counter[tuple[str, Refusal]] = Counter()
        self._at = -REFUSALS_EVERY

    def take(self, refusals: Counter[tuple[str, Refusal]], now: float,
             force: bool = False) -> Counter[tuple[str, Refusal]]:
        """The refusals new since the last take that returned any (none while the last
        report is too recent, unless ``force``). Called under the role's refusal lock."""
        if not force and now - self._at < REFUSALS_EVERY:
            return Counter()
        new = refusals - self._seen
        if new:
            self._seen, self._at = refusals.copy(), now
        return new


class _Refused(Exception):
    def __init__(self, reason: Refusal, detail: str) -> None:
        super().__init__(detail)
        self.reason, self.detail = reason, detail


OnRaw = Callable[[str, bytes, Message | None, str | None, int | None], None]
"""``on_raw(topic, payload, message, refused, stamp)`` of :meth:`Role.subscribe_raw`:
``message`` when the payload passed, else ``refused`` (one line: the key and why) — both None
for a key of no known shape (no message to check it against); ``stamp``: the router's
(:data:`bus.link.OnStamped`)."""


class Role(Closing):
    """An opened role: call :meth:`close` (or use ``with``) when done."""

    def __init__(self, name: str, rid: int, cfg: Config, keys: Keys, link: Transport) -> None:
        self.name, self.id, self.cfg, self.keys, self.link = name, rid, cfg, keys, link
        self.stopping = threading.Event()
        self.stopped_by: str | None = None
        """The signal that set ``stopping`` (SIGINT, SIGTERM), if one did."""
        self.malformed = 0
        """Payloads refused by :meth:`subscribe` and :meth:`subscribe_raw` so far."""
        self._reported_malformed = 0
        """:attr:`malformed` at the last :meth:`report_malformed` that published any."""
        self.refusals: Counter[tuple[str, Refusal]] = Counter()
        """Refused payloads by (topic, reason)."""
        self._last_detail: dict[tuple[str, Refusal], str] = {}
        self._logged = _Since()
        self._reported = _Since()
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

        def on_stop(sig: signal.Signals) -> None:
            role.stopped_by = role.stopped_by or sig.name

        stop_on_signals(role.stopping, on_stop)
        return role

    # -- receiving --------------------------------------------------------------------------

    def _mismatch(self, key: Key | None, msg: Message) -> tuple[Refusal, str] | None:
        """Why ``msg`` does not belong on ``key`` in this run, or None."""
        tick = getattr(msg, "tick", None)
        if tick is not None and tick > self._last_tick:
            return Refusal.PAST_END, f"tick {tick} is beyond the run's last ({self._last_tick})"
        names = None if key is None or key.id is None else _NAMES.get(key.kind)
        if key is None or names is None:
            return None
        known = self._leaders if names is Names.LEADER else self._robots
        mid = getattr(msg, "id", None)
        if mid != key.id:
            return Refusal.WRONG_ID, f"{type(msg).__name__} of id {mid} on the key of id {key.id}"
        if mid not in known:
            return Refusal.UNKNOWN_ID, f"id {mid} is not in the run's config"
        return None

    def admit(self, topic: str, payload: bytes, model: type[M]) -> M:
        """The one check of every payload a role takes: decoded as ``model`` by the codec and
        checked against its key and the run. A refusal is counted by topic and reason and
        raised (its message one line: the key and why)."""
        try:
            msg = codec.decode(model, payload, topic)
        except MessageError as err:
            raise self._refused(topic, Refusal.UNDECODABLE, str(err)) from None
        why = self._mismatch(parse(topic), msg)
        if why is not None:
            raise self._refused(topic, why[0], f"{topic}: {why[1]}")
        return msg

    def _refused(self, topic: str, reason: Refusal, detail: str) -> _Refused:
        with self._bad_lock:
            self.malformed += 1
            self.refusals[topic, reason] += 1
            self._last_detail[topic, reason] = detail
        return _Refused(reason, detail)

    def _blocked(self, topic: str, msg: Message) -> bool:
        """The config's faults: True when this delivery is to be dropped."""
        if not self.faults:
            return False
        self.faults.saw(getattr(msg, "t", 0.0))
        return self.faults.blocks(parse(topic))

    def subscribe(self, key: str, model: type[M], on_message: Callable[[M], None]
                  ) -> Subscription:
        """``on_message(msg)`` for every payload on ``key`` that is a valid ``model``."""

        def on_bytes(full_key: str, payload: bytes) -> None:
            topic = self.keys.topic(full_key)
            try:
                msg = self.admit(topic, payload, model)
            except _Refused:
                return None
            if not self._blocked(topic, msg):
                on_message(msg)

        return self.link.subscribe(key, on_bytes)

    def subscribe_raw(self, key: str, on_raw: OnRaw) -> Subscription:
        """Every payload on ``key`` (a wildcard, say the run's whole key space) with the
        message its topic carries, through the same :meth:`admit` and fault gates as
        :meth:`subscribe`: for the roles that keep the bytes (the recorder's log). A refused
        payload is handed on with why (and counted), not queued as an event."""

        def on_stamped(full_key: str, payload: bytes, stamp: int | None) -> None:
            topic = self.keys.topic(full_key)
            model = model_for(topic)
            if model is None:
                return on_raw(topic, payload, None, None, stamp)
            try:
                msg = self.admit(topic, payload, model)
            except _Refused as err:
                return on_raw(topic, payload, None, err.detail, stamp)
            if not self._blocked(topic, msg):
                on_raw(topic, payload, msg, None, stamp)
            return None

        return self.link.subscribe_stamped(key, on_stamped)

    def log_refusals(self, out: IO[str] | None = None, *, force: bool = False) -> None:
        """Print the refusals since the last report, one line per (topic, reason) with its
        count and latest detail, at most every REFUSALS_EVERY seconds (``force``: now)."""
        with self._bad_lock:
            new = self._logged.take(self.refusals, time.monotonic(), force)
            detail = {k: self._last_detail[k] for k in new}
        if not new:
            return
        out = sys.stderr if out is None else out
        lines = new.most_common()
        for (topic, reason), n in lines[:_REFUSAL_LINES]:
            print(f"{self.name} {self.id}: refused {n} on {topic} ({reason.value}): "
                  f"{detail[topic, reason]}", file=out)
        if len(lines) > _REFUSAL_LINES:
            rest = lines[_REFUSAL_LINES:]
            print(f"{self.name} {self.id}: refused {sum(n for _, n in rest)} more on "
                  f"{len(rest)} other (key, reason) pairs", file=out)
        out.flush()

    def watch(self, role: str, on_change: Callable[[int, bool], None]) -> Subscription:
        """``on_change(id, alive)`` as the liveliness tokens of ``role`` come and go."""

        def on_token(token: str, alive: bool) -> None:
            key = self.keys.parse(token)
            if key is not None and key.id is not None:
                on_change(key.id, alive)

        return self.link.watch_tokens(self.keys.alive_all(role), on_token)

    def watch_tokens(self, on_token: Callable[[str, bool], None]) -> Subscription:
        """``on_token(topic, alive)`` as any member's liveliness token comes and goes."""

        def on_full(token: str, alive: bool) -> None:
            on_token(self.keys.topic(token), alive)

        return self.link.watch_tokens(self.keys.alive_all(), on_full)

    def await_members(self, tokens: set[str], timeout: float) -> bool:
        """Block until every token in ``tokens`` is alive (False on timeout or stop)."""
        return self.link.await_tokens(self.keys.alive_all(), tokens.issubset, timeout,
                                      self.stopping.is_set)

    def report_malformed(self, tick: int, t: float) -> None:
        """Publish one ``malformed`` event per (key, reason) refused since the last report,
        with how many and the latest one's detail, at most every :data:`REFUSALS_EVERY`
        seconds: a flood of forgeries is a few events a second, not one per payload."""
        if self.malformed == self._reported_malformed:
            return  # nothing refused since the last report: the every-tick case, lock-free
        with self._bad_lock:
            new = self._reported.take(self.refusals, time.monotonic())
            if new:
                self._reported_malformed = self.malformed
            details = [(n, self._last_detail[key]) for key in self.refusals
                       if (n := new[key])]  # in the order they were first refused
        for n, detail in details:
            self.event(EventKind.MALFORMED, tick, t,
                       detail=detail if n == 1 else f"{n} refused like this: {detail}")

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
        """Publish one of this role's events (``event/<role>/<id>``)."""
        self._events.put(Event(role=self.name, id=self.id, tick=tick, t=t, kind=kind,
                               peer=peer, detail=detail))

    def close(self) -> None:
        """Withdraw the liveliness token and close the session."""
        if self._token is not None:
            self._token.undeclare()
        self.link.close()
