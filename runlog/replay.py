"""``swarm replay``: a log's wire messages republished on Zenoh, in file order.

With ``speed`` > 0 the gaps between log times are kept (divided by ``speed``): sim time in a
lockstep log, wall time in a realtime one; with ``speed`` 0 as fast as the link takes them.
Only the run's own keys are republished (topics of the key space,
:func:`swarm.wire.keys.parse`); a log with none (another program's MCAP) is one error line,
exit 1. Every put uses CongestionControl.BLOCK, so nothing is dropped and one session's
messages arrive in the order they were put. Derived channels (``/...``) are not republished:
a recorder listening to the replay derives them again.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from bus.link import Link, RawPublisher
from bus.session import SessionError, free_port
from swarm.wire.keys import Keys, new_run_id, parse

from .logfile import LogError, read_log
from .metadata import recording_in
from .topics import is_wire

__all__ = ["replay"]


def replay(
    path: str | Path,
    *,
    speed: float = 1.0,
    run_id: str | None = None,
    endpoint: str | None = None,
    wait_for: int = 0,
    wait_timeout: float = 60.0,
    overrides: dict[str, object] | None = None,
) -> int:
    try:
        log = read_log(path, keep=lambda t: is_wire(t) and parse(t) is not None)
        log.require_undamaged()
    except LogError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    if not log.messages:
        others = f" (its {log.message_count:,} messages are on other topics)" \
            if log.message_count else ""
        print(f"error: {path}: no swarm wire messages to replay{others}: not a log `swarm "
              "recorder` wrote?", file=sys.stderr)
        return 1
    rid = run_id or recording_in(log.metadata).get("run_id") or new_run_id()
    keys = Keys(rid)
    if endpoint is None:
        endpoint, mode = f"tcp/127.0.0.1:{free_port()}", "router"
    else:
        mode = "client"
    try:
        link = Link.open(mode=mode, endpoint=endpoint, overrides=overrides)
    except SessionError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    with link:
        where = "listening on" if mode == "router" else "connected to"
        print(f"replay: {where} {endpoint}, run id {rid}, {len(log.messages)} messages",
              flush=True)
        if wait_for > 0 and not link.await_tokens(keys.alive_all("recorder"),
                                                  lambda alive: len(alive) >= wait_for,
                                                  wait_timeout):
            print(f"error: no {wait_for} recorder(s) of run {rid} within {wait_timeout:g} s",
                  file=sys.stderr)
            return 1
        publishers: dict[str, RawPublisher] = {}
        t0_log = log.messages[0].log_time if log.messages else 0
        t0 = time.monotonic()
        for m in log.messages:
            if speed > 0:
                lag = t0 + (m.log_time - t0_log) / 1e9 / speed - time.monotonic()
                if lag > 0:
                    time.sleep(lag)  # pacing to the recorded timing, not synchronisation
            pub = publishers.get(m.topic)
            if pub is None:
                pub = publishers[m.topic] = link.publisher(keys.key(m.topic), block=True)
            pub.put(m.data)
        print(f"replay: published {len(log.messages)} messages on {keys.everything} "
              f"in {time.monotonic() - t0:.2f} s", flush=True)
        for pub in publishers.values():
            pub.undeclare()
    return 0
