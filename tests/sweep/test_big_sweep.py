"""A sweep stays responsive at any size (issue 28, finding 5): a grid of 10⁶ points states
its size before it starts, shows its progress bar at once, holds no memory per point, and
Ctrl-C at any moment ends it within seconds, saying what was kept."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import psutil
import pytest

from ..conftest import CONFIGS, ROOT


class _Sweep:
    """``swarm sweep`` over a 1000 x 1000 grid, its stderr read as it comes."""

    def __init__(self, out: Path) -> None:
        values = ",".join(repr(0.5 + k / 2000) for k in range(1000))
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "launcher.cli", "sweep", str(CONFIGS / "two_leaders.toml"),
             "--set", f"formation.k_a={values}", "--set", f"tracking.k1={values}",
             "--set", "run.duration=1", "-o", str(out), "--jobs", "1", "--progress"],
            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        self.started = time.monotonic()
        self.err = b""
        self._grew = threading.Condition()
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        assert self.proc.stderr is not None
        while chunk := os.read(self.proc.stderr.fileno(), 4096):
            with self._grew:
                self.err += chunk
                self._grew.notify_all()
        with self._grew:
            self._grew.notify_all()

    def wait_for(self, text: bytes, timeout: float = 60.0) -> float:
        """Seconds from the start until ``text`` is on stderr."""
        with self._grew:
            assert self._grew.wait_for(lambda: text in self.err or self.proc.poll() is not None,
                                       timeout), self.err[-2000:].decode(errors="replace")
        assert text in self.err, self.err[-2000:].decode(errors="replace")
        return time.monotonic() - self.started

    def interrupt(self) -> tuple[int, float, str]:
        """SIGINT; the exit code, the seconds it took to exit, the last line it printed."""
        at = time.monotonic()
        self.proc.send_signal(signal.SIGINT)
        code = self.proc.wait(timeout=60)
        took = time.monotonic() - at
        with self._grew:
            self._grew.wait_for(lambda: self.err.endswith(b"\n"), 5)
        lines = re.split(r"[\r\n]+", self.err.decode(errors="replace").strip())
        return code, took, lines[-1]  # after the bar's last redraw


def _rows(out: Path) -> int:
    return len((out / "sweep.csv").read_text().splitlines()) - 1


@pytest.mark.slow
def test_a_million_points_start_at_once_and_ctrl_c_keeps_the_truth(tmp_path: Path) -> None:
    out = tmp_path / "big"
    sweep = _Sweep(out)
    try:
        assert sweep.wait_for(b"1,000,000 points") < 30  # said before anything runs
        sweep.wait_for(b"sweep:")  # the bar
        sweep.wait_for(b"expected time: about ", timeout=120)  # once the first point is done
        assert psutil.Process(sweep.proc.pid).memory_info().rss < 400 << 20
        code, took, last = sweep.interrupt()
    finally:
        sweep.proc.kill()
    assert code == 130 and took < 10, (code, took)
    kept = _rows(out)
    assert kept >= 1
    assert last == (f"interrupted: {kept:,} finished point{'s' if kept != 1 else ''} kept in "
                    f"{out / 'sweep.csv'}; the same command resumes the sweep"), last


@pytest.mark.slow
def test_ctrl_c_before_any_point_finished_exits_at_once(tmp_path: Path) -> None:
    out = tmp_path / "big"
    sweep = _Sweep(out)
    try:
        sweep.wait_for(b"sweep:")
        code, took, last = sweep.interrupt()
    finally:
        sweep.proc.kill()
    assert code == 130 and took < 10, (code, took, sweep.err[-500:])
    assert b"Traceback" not in sweep.err, sweep.err[-3000:].decode(errors="replace")
    kept = _rows(out)
    assert last.startswith(f"interrupted: {kept:,} finished point"), last
