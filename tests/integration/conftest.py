"""Harness for tests that start `swarm up` as a real OS process tree.

Each run gets its own run id, port (chosen by the launcher) and output directory, so the
tests can run in parallel. Readiness is read from the launcher's own output lines, and
progress from the run's Zenoh keys through a client session of the test's own.
"""

from __future__ import annotations

import queue
import re
import subprocess
import sys
import threading
import time
import tomllib
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from bus.access import client_auth, read_credentials, username
from bus.session import open_session, zenoh_config
from launcher.up import OBSERVER
from swarm.wire.keys import Keys, new_run_id

# Re-exported (the tests here have long imported them from this conftest): defined once, in
# tests/conftest.py.
from ..conftest import CONFIGS as CONFIGS
from ..conftest import ROOT as ROOT


def variant(src: Path, dst: Path, run: dict[str, object] | None = None,
            tables: str = "") -> Path:
    """A copy of config ``src`` with [run] keys replaced and TOML ``tables`` appended."""
    text = src.read_text()
    for key, value in (run or {}).items():
        literal = f'"{value}"' if isinstance(value, str) else repr(value)
        text, n = re.subn(rf"(?m)^{key}\s*=.*$", f"{key} = {literal}", text, count=1)
        if n == 0:
            text = text.replace("[run]\n", f"[run]\n{key} = {literal}\n", 1)
    dst.write_text(text + "\n" + tables)
    tomllib.loads(dst.read_text())
    return dst


class UpRun:
    """A running `swarm up`, its output lines, and a Zenoh client on its router."""

    def __init__(self, config: Path, out: Path, *args: str) -> None:
        self.run_id = new_run_id()
        self.keys = Keys(self.run_id)
        self.out = out
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "launcher.cli", "up", str(config), "--out", str(out),
             "--run-id", self.run_id, "--no-progress", *args],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
        self.lines: list[str] = []
        self._q: queue.SimpleQueue[str | None] = queue.SimpleQueue()
        threading.Thread(target=self._pump, daemon=True).start()
        first = self.wait_for(r"^run \w+: \d+ processes on (\S+)")
        self.endpoint = re.search(r"on (tcp/\S+)", first).group(1)  # type: ignore[union-attr]
        self._session: zenoh.Session | None = None

    def _pump(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self._q.put(line.rstrip("\n"))
        self._q.put(None)

    def wait_for(self, pattern: str, timeout: float = 120.0) -> str:
        """The first (new) output line matching ``pattern``; fails on timeout or exit."""
        until = time.monotonic() + timeout
        while True:
            try:
                line = self._q.get(timeout=max(0.01, until - time.monotonic()))
            except queue.Empty:
                pytest.fail(f"no line matching {pattern!r} in {timeout} s:\n" + self.output)
            if line is None:
                self._q.put(None)
                pytest.fail(f"swarm up ended before {pattern!r}:\n" + self.output)
            self.lines.append(line)
            if re.search(pattern, line):
                return line

    @property
    def output(self) -> str:
        return "\n".join(self.lines)

    @property
    def session(self) -> zenoh.Session:
        """A client of the run's router as its read-only observer member."""
        if self._session is None:
            self._session = self.session_as(OBSERVER)
        return self._session

    def session_as(self, member: tuple[str, int]) -> zenoh.Session:
        """A client of the run's router with a member's credentials (the caller closes it)."""
        cred = read_credentials(self.out / "secrets" / f"{username(*member)}.json")
        return open_session(zenoh_config(mode="client", endpoint=self.endpoint,
                                         overrides=client_auth(cred)))

    def wait_tick(self, tick: int, timeout: float = 120.0) -> None:
        """Block until the world's clock reaches ``tick`` (seen on the run's own keys)."""
        reached = threading.Event()

        def on_clock(sample: zenoh.Sample) -> None:
            if int(sample.payload.to_string().split('"tick":')[1].split(",")[0]) >= tick:
                reached.set()

        sub = self.session.declare_subscriber(self.keys.clock, on_clock)
        try:
            assert reached.wait(timeout), f"tick {tick} not reached:\n{self.output}"
        finally:
            sub.undeclare()

    def finish(self, timeout: float = 600.0) -> int:
        try:
            code = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            pytest.fail("swarm up did not finish:\n" + self.output)
        while (line := self._q.get()) is not None:
            self.lines.append(line)
        if self._session is not None:
            self._session.close()
        return code


@pytest.fixture
def up_runs() -> Iterator[list[UpRun]]:
    """Collects runs so a failing test never leaves a launcher behind."""
    runs: list[UpRun] = []
    yield runs
    for r in runs:
        if r.proc.poll() is None:
            r.proc.terminate()
            r.proc.wait(timeout=30)
