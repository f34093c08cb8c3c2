"""Harness for the recorder tests: a short §6.2 run as the runtime's wire messages, a Zenoh
router of the test's own on a free loopback port, and recorder processes on it.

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
import tomllib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import zenoh

from bus.session import free_port, open_session, zenoh_config
from recorder.logfile import LogError, LogReadout, LogWriter, read_log
from recorder.recording import Recording, decode_sample
from recorder.synthetic import runtime_messages
from swarm.codec import encode
from swarm.config import Config, parse_config
from swarm.keys import Keys, new_run_id
from swarm.messages import Message, WorldClock
from swarm.sim import simulate
from swarm.trajectory import Trajectory

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs"
DURATION = 1.5
"""Seconds of the §6.2 run the tests record: 150 ticks, about 1,800 wire messages."""


def short_config(dst: Path, duration: float = DURATION, mode: str = "lockstep") -> Path:
    """configs/two_leaders.toml with a shorter [run] duration (and the given mode)."""
    text = (CONFIGS / "two_leaders.toml").read_text()
    text = re.sub(r"(?m)^duration\s*=.*$", f"duration = {duration!r}", text, count=1)
    text = re.sub(r'(?m)^mode\s*=.*$', f'mode = "{mode}"', text, count=1)
    dst.write_text(text)
    return dst


@dataclass(frozen=True)
class Scenario:
    config_path: Path
    cfg: Config
    traj: Trajectory
    messages: list[tuple[str, Message]]


@pytest.fixture(scope="session")
def scenario(tmp_path_factory: pytest.TempPathFactory) -> Scenario:
    path = short_config(tmp_path_factory.mktemp("cfg") / "two_leaders_short.toml")
    cfg = parse_config(tomllib.loads(path.read_text()))
    traj = simulate(cfg)
    return Scenario(path, cfg, traj, list(runtime_messages(traj)))


def write_log(path: Path, sc: Scenario, messages: list[tuple[str, Message]] | None = None,
              extra: Sequence[tuple[str, bytes]] = ()) -> Path:
    """Record ``messages`` (default: the scenario's) into ``path`` without Zenoh."""
    writer = LogWriter(path)
    rec = Recording(writer, sc.cfg, run_id="offline", config_text=sc.config_path.read_bytes(),
                    config_path=str(sc.config_path))
    for n, (topic, msg) in enumerate(messages if messages is not None else sc.messages):
        rec.add(decode_sample(topic, encode(msg), time.time_ns()))
        if n % 300 == 299:
            writer.flush()  # as the recorder process does every FLUSH_INTERVAL
    for topic, payload in extra:
        rec.add(decode_sample(topic, payload, time.time_ns()))
    rec.finish("test")
    return path


@pytest.fixture(scope="session")
def good_log(scenario: Scenario, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The scenario recorded offline (no Zenoh), as the recorder process would write it."""
    return write_log(tmp_path_factory.mktemp("log") / "good.mcap", scenario)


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


@pytest.fixture(scope="session")
def viewer_modules() -> Path:
    """node_modules with the pinned Foxglove Studio build, React and playwright-core, and
    Chromium and Node present (tests/recorder/viewer_harness.py); skips when impossible."""
    from .viewer_harness import viewer_modules as install

    return install()
