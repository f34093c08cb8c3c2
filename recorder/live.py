"""The live view: the recorder's derived channels, served while the run goes, over the Foxglove
WebSocket protocol to a running Foxglove Studio.

Which protocol. Foxglove Studio 1.48 speaks the subprotocol ``foxglove.websocket.v1``; the
official ``foxglove-sdk`` server (0.16 to 0.30) accepts only ``foxglove.sdk.v1``, and Studio
1.48 refuses it. So this serves with the deprecated ``foxglove-websocket`` 0.1.4 package
(``FoxgloveServer``), which speaks ``foxglove.websocket.v1`` (on ``websockets``' legacy
server). A newer Foxglove app that speaks ``foxglove.sdk.v1`` would need ``foxglove-sdk``
instead; :class:`LiveServer` is the only place that names the package.

What it serves: exactly what the log's derived channels hold — the same
:class:`runlog.derive.Deriver`, fed from the wire the way the recorder feeds it, with the
same log-time rule (lockstep: the start's whole wall second + sim time; realtime: the wall
clock at receipt), the same channel names, schemas (Foxglove's own for the 3D channels, in
metres) and payloads. So the shipped layout (``runlog/layouts/swarm.json``) works live.

Entry point: ``python -m recorder.live CONFIG --connect ENDPOINT --run-id ID [--port 8765]``
(a role like the others: it subscribes to the run's whole key space through its Role, read only,
so it takes only what every role would take, and declares
``alive/live/<id>``; it ends on the world's final clock, after ``--linger`` seconds). In
Studio: Open connection ▸ Foxglove WebSocket ▸ ``ws://HOST:PORT``.
"""

from __future__ import annotations

import argparse
import asyncio
import queue
import sys
import threading
import time
from collections.abc import Sequence
from concurrent.futures import Future
from typing import Any

from foxglove_websocket.server import (  # type: ignore[import-untyped]
    FoxgloveServer,
    FoxgloveServerListener,
)

from bus.args import role_main
from bus.role import Role
from runlog.derive import Deriver, Record
from runlog.recording import Sample
from swarm.config.model import Config, Mode
from swarm.wire.codec import MESSAGE_ENCODING
from swarm.wire.messages import Message, WorldClock

__all__ = ["PROTOCOL", "LiveFeed", "LiveServer", "main", "serve_live"]

PROTOCOL = "foxglove.websocket.v1"
"""The WebSocket subprotocol served (the one Foxglove Studio 1.48 asks for)."""

_MAX_PENDING = 2000
"""Batches queued for the clients at most; beyond that a batch is dropped (and counted):
a slow viewer must never hold up the run (only the latest frame matters to it)."""


class _Subscriptions(FoxgloveServerListener):  # type: ignore[misc]
    """The channels some client subscribes to, told by the server's own callbacks."""

    def __init__(self) -> None:
        self.channels: set[int] = set()
        self.changed = threading.Condition()

    def on_subscribe(self, server: FoxgloveServer, channel_id: int) -> None:
        with self.changed:
            self.channels.add(channel_id)
            self.changed.notify_all()

    def on_unsubscribe(self, server: FoxgloveServer, channel_id: int) -> None:
        with self.changed:
            self.channels.discard(channel_id)
            self.changed.notify_all()


class LiveServer:
    """A Foxglove WebSocket server in a thread of its own (its own asyncio loop).

    :meth:`publish` is thread-safe and never blocks: each channel is advertised on its first
    record (topic, the codec's message encoding, schema name and schema as the log has them)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, name: str = "swarm") -> None:
        self.host = host
        self.port = port
        self.name = name
        self.dropped = 0
        """Batches dropped because the clients were too slow."""
        self.sent = 0
        """Records handed to the server (whether or not a client subscribed)."""
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._run, name="live-server", daemon=True)
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._stop: asyncio.Event | None = None
        self._server: Any = None
        self._channels: dict[str, int] = {}
        self._pending = 0
        self._lock = threading.Lock()
        self._subscriptions = _Subscriptions()

    def start(self) -> int:
        """Start serving; the port it listens on (``port=0`` picks a free one)."""
        self._thread.start()
        self._ready.wait()
        if self._error is not None:
            raise OSError(f"live view: cannot serve on {self.host}:{self.port} "
                          f"({self._error})") from self._error
        return self.port

    def _run(self) -> None:
        asyncio.set_event_loop(self._loop)
        self._loop.run_until_complete(self._main())

    async def _main(self) -> None:
        self._stop = asyncio.Event()
        try:
            server = FoxgloveServer(self.host, self.port, self.name,
                                    supported_encodings=[MESSAGE_ENCODING])
            server.set_listener(self._subscriptions)
            server.start()
            ws = await server.wait_opened()
        except (OSError, asyncio.CancelledError) as err:
            self._error = err
            self._ready.set()
            return
        self._server = server
        self.port = ws.sockets[0].getsockname()[1]
        self._ready.set()
        await self._stop.wait()
        server.close()
        await server.wait_closed()

    def publish(self, records: Sequence[Record]) -> None:
        """Send ``records`` to every subscribed client (in order), without waiting."""
        if not records or self._server is None:
            return
        with self._lock:
            if self._pending >= _MAX_PENDING:
                self.dropped += 1
                return
            self._pending += 1
        future: Future[None] = asyncio.run_coroutine_threadsafe(self._send(list(records)),
                                                                self._loop)
        future.add_done_callback(self._done)

    def _done(self, _: Future[None]) -> None:
        with self._lock:
            self._pending -= 1

    async def _send(self, records: list[Record]) -> None:
        for rec in records:
            cid = self._channels.get(rec.topic)
            if cid is None:
                cid = await self._server.add_channel({
                    "topic": rec.topic, "encoding": MESSAGE_ENCODING, "schemaName": rec.schema_name,
                    "schema": rec.schema.decode(),
                })
                self._channels[rec.topic] = cid
            await self._server.send_message(cid, rec.log_time, rec.data)
            self.sent += 1

    def wait_subscribed(self, topic: str, timeout: float = 10.0) -> bool:
        """Wait until a client subscribes to ``topic`` (advertised on its first record); from
        then on what :meth:`publish` is given for it reaches that client."""
        subs = self._subscriptions
        with subs.changed:
            return subs.changed.wait_for(
                lambda: self._channels.get(topic) in subs.channels, timeout)

    def flush(self, timeout: float = 10.0) -> None:
        """Wait until what was published has been handed to the clients."""
        until = time.monotonic() + timeout
        while time.monotonic() < until:
            with self._lock:
                if self._pending == 0:
                    return
            time.sleep(0.01)  # polling a counter the server thread decrements

    def close(self) -> None:
        if self._stop is not None and self._thread.is_alive():
            self._loop.call_soon_threadsafe(self._stop.set)
        self._thread.join(timeout=10)


class LiveFeed:
    """Wire samples in, derived records out: the recorder's :class:`Deriver` with the
    recorder's log-time rule (see :mod:`runlog.recording`). Pure: no I/O, no Zenoh."""

    def __init__(self, cfg: Config, *, started_ns: int | None = None) -> None:
        self.lockstep = cfg.run.mode == Mode.LOCKSTEP
        start = time.time_ns() if started_ns is None else started_ns
        self.time_base_ns = start - start % 1_000_000_000 if self.lockstep else 0
        self.deriver = Deriver(cfg, time_base_ns=self.time_base_ns)
        self.final = False
        """The world's final clock has arrived."""

    def feed(self, sample: Sample) -> list[Record]:
        msg = sample.message
        if msg is None:
            return []
        if isinstance(msg, WorldClock) and msg.final:
            self.final = True
        return self.deriver.feed(msg, self._log_time(msg, sample.wall), sample.wall,
                                 sample.stamp)

    def finish(self) -> list[Record]:
        return self.deriver.finish()

    def _log_time(self, msg: Message, wall: int) -> int:
        t = getattr(msg, "t", None)
        if not self.lockstep or not isinstance(t, float):
            return wall
        return self.time_base_ns + round(t * 1e9)


def serve_live(role: Role, args: argparse.Namespace) -> int:
    """The live role's body: serve the derived channels until the world's final clock (plus
    ``--linger`` seconds) or SIGINT/SIGTERM."""
    keys = role.keys
    feed = LiveFeed(role.cfg)
    server = LiveServer(args.host, args.port)
    try:
        port = server.start()
    except OSError as err:
        print(f"error: {err}", file=sys.stderr, flush=True)
        return 1
    inbox: queue.SimpleQueue[Sample] = queue.SimpleQueue()

    def on_raw(topic: str, payload: bytes, msg: Message | None, refused: str | None,
               stamp: int | None) -> None:
        if msg is not None:  # only what every role would take (Role.admit); the loop derives
            inbox.put(Sample(topic, payload, time.time_ns(), msg, None, stamp))

    sub = role.subscribe_raw(keys.everything, on_raw)
    role.announce()
    print(f"live: serving the derived channels of {keys.everything} over {PROTOCOL} on "
          f"ws://{args.host}:{port} ({role.cfg.run.mode.value})", flush=True)
    try:
        while not role.stopping.is_set() and not feed.final:
            try:
                sample = inbox.get(timeout=0.25)
            except queue.Empty:
                role.log_refusals()
                continue
            server.publish(feed.feed(sample))
            role.log_refusals()
        server.publish(feed.finish())
        server.flush()
        if feed.final and args.linger > 0:
            role.stopping.wait(args.linger)
    finally:
        sub.undeclare()
        server.close()
    print(f"live: served {server.sent} records ({server.dropped} batches dropped for slow "
          f"viewers)", flush=True)
    return 0


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--host", default="127.0.0.1", help="address to serve on")
    p.add_argument("--port", type=int, default=8765, help="TCP port (0: a free one)")
    p.add_argument("--linger", type=float, default=0.0, metavar="SECONDS",
                   help="keep serving this long after the run's end")


def main(argv: Sequence[str] | None = None) -> int:
    return role_main("live", serve_live, argv, add_arguments=_add_arguments,
                     description="serve the run's derived channels to Foxglove Studio "
                                 f"over the Foxglove WebSocket protocol ({PROTOCOL})")


if __name__ == "__main__":
    sys.exit(main())
