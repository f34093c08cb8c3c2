"""Harness for the recorder role's tests: a Zenoh router of the test's own on a free
loopback port, and recorder processes on it, fed the log library's scenario
(tests/runlog/conftest.py).

Readiness is the recorder's liveliness token, seen by the session that publishes (the
recorder declares it after its subscriber, so a publisher that sees the token is heard);
completion is read back from the recorder's file, which it flushes at least every second.
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import zenoh

from bus.session import free_port, open_session, zenoh_config
from runlog.logfile import LogError, LogReadout, read_log
from swarm.wire.codec import encode
from swarm.wire.keys import Keys, new_run_id
from swarm.wire.messages import Message, WorldClock
from tests.conftest import ROOT
from tests.runlog.conftest import (
    Scenario,
    good_log,
    scenario,
    short_config,
    viewer_modules,
    write_log,
)

__all__ = ["Scenario", "good_log", "scenario", "short_config", "viewer_modules",
           "write_log"]


@pytest.fixture
def router() -> Iterator[tuple[zenoh.Session, str]]:
    """A router session of the test's own on a free loopback port, and its endpoint."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    session = open_session(zenoh_config(mode="router", endpoint=endpoint))
    yield session, endpoint
    session.close()


class RecorderProc:
    """`swarm recorder` as a real OS process on the test's router."""

    def __init__(self, config: Path, endpoint: str, run_id: str, output: Path) -> None:
        self.output = output
        self.run_id = run_id
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "launcher.cli", "recorder", str(config), "--connect", endpoint,
             "--run-id", run_id, "--output", str(output)],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
        self.lines: list[str] = []
        self._new_line = threading.Condition()
        self._pump = threading.Thread(target=self._read, daemon=True)
        self._pump.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            with self._new_line:
                self.lines.append(line.rstrip("\n"))
                self._new_line.notify_all()

    def wait_line(self, pattern: str, timeout: float = 30.0) -> str:
        """The first output line matching ``pattern`` (waits for it to be printed)."""
        found: list[str] = []

        def match() -> bool:
            found[:] = [ln for ln in self.lines if re.search(pattern, ln)][:1]
            return bool(found)

        with self._new_line:
            assert self._new_line.wait_for(match, timeout), f"no {pattern!r} in:\n{self.text}"
        return found[0]

    @property
    def text(self) -> str:
        return "\n".join(self.lines)

    def stop(self, sig: signal.Signals = signal.SIGINT, timeout: float = 30.0) -> int:
        self.proc.send_signal(sig)
        code = self.proc.wait(timeout=timeout)
        self._pump.join(timeout=5)
        return code


def wait_for_token(session: zenoh.Session, key: str, timeout: float = 30.0) -> None:
    """Block until the liveliness token ``key`` is alive, as seen from ``session``."""
    seen = threading.Event()

    def on_token(sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            seen.set()

    sub = session.liveliness().declare_subscriber(key, on_token, history=True)
    try:
        assert seen.wait(timeout), f"no liveliness token {key} within {timeout} s"
    finally:
        sub.undeclare()


def wait_for_log(path: Path, predicate: Any, timeout: float = 30.0) -> LogReadout:
    """Read ``path`` until ``predicate(readout)`` holds (the writer flushes every 0.5 s)."""
    until = time.monotonic() + timeout
    last: LogReadout | None = None
    while time.monotonic() < until:
        try:
            last = read_log(path)
        except LogError:
            last = None
        if last is not None and predicate(last):
            return last
        time.sleep(0.1)  # polling a file for a condition, not synchronising on a delay
    counts = dict(last.counts) if last is not None else None
    pytest.fail(f"{path}: condition not met within {timeout} s (counts: {counts})")


@pytest.fixture
def recorders() -> Iterator[list[RecorderProc]]:
    procs: list[RecorderProc] = []
    yield procs
    for p in procs:
        if p.proc.poll() is None:
            p.proc.kill()
            p.proc.wait(timeout=10)


@pytest.fixture
def start_recorder(router: tuple[zenoh.Session, str], recorders: list[RecorderProc]) -> Any:
    """start_recorder(config, output, run_id=None) -> a live recorder (token seen)."""
    session, endpoint = router

    def start(config: Path, output: Path, run_id: str | None = None) -> RecorderProc:
        rid = run_id or new_run_id()
        rec = RecorderProc(config, endpoint, rid, output)
        recorders.append(rec)
        try:
            wait_for_token(session, Keys(rid).alive("recorder", 0))
        except AssertionError:
            rec.proc.kill()
            rec.proc.wait()
            rec._pump.join(timeout=5)
            raise AssertionError(f"recorder not live:\n{rec.text}") from None
        return rec

    return start


def publish(session: zenoh.Session, run_id: str, messages: list[tuple[str, Message]],
            pace: float | None = None, stop: threading.Event | None = None) -> None:
    """Put every message under the run's root, in order, never dropping (BLOCK); with
    ``pace`` (the run's dt), tick by tick at wall speed, until ``stop`` is set."""
    keys = Keys(run_id)
    pubs: dict[str, zenoh.Publisher] = {}
    start = time.monotonic()
    for topic, msg in messages:
        if stop is not None and stop.is_set():
            break
        if pace is not None and isinstance(msg, WorldClock):
            lag = start + msg.tick * pace - time.monotonic()
            if lag > 0:
                time.sleep(lag)  # pacing the publisher like a clock, not synchronising
        pub = pubs.get(topic)
        if pub is None:
            pub = pubs[topic] = session.declare_publisher(
                f"{keys.root}/{topic}", congestion_control=zenoh.CongestionControl.BLOCK)
        pub.put(encode(msg))
    for pub in pubs.values():
        pub.undeclare()


def wire_count(log: LogReadout) -> int:
    return sum(n for topic, n in log.counts.items() if not topic.startswith("/"))


