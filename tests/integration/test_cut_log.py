"""A recorder killed mid-run leaves a log that ``--verify`` calls INCOMPLETE, exit 3, never a
divergence — the log itself and ``swarm log recover``'s copy of it (issue 28, finding 3)."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import psutil
import pytest

from .conftest import CONFIGS, ROOT, UpRun, variant


def _swarm(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "launcher.cli", *args], capture_output=True,
                          text=True, cwd=ROOT, timeout=300)


@pytest.mark.slow
def test_the_log_of_a_recorder_killed_mid_run_is_incomplete(tmp_path: Path,
                                                            up_runs: list[UpRun]) -> None:
    cfg = variant(CONFIGS / "two_leaders.toml", tmp_path / "a.toml", run={"duration": 60.0})
    run = UpRun(cfg, tmp_path / "run")
    up_runs.append(run)
    run.wait_for(r"^all \d+ roles live")
    run.wait_tick(1500)  # a few of the recorder's one-second flushes are in the file
    recorder, = (p for p in psutil.Process(run.proc.pid).children()
                 if "recorder" in p.cmdline())
    recorder.send_signal(signal.SIGKILL)
    assert run.finish() == 1
    assert "the recorder failed: run stopped" in run.output
    log = tmp_path / "run" / "log.mcap"
    copy = tmp_path / "recovered.mcap"
    assert _swarm("log", "recover", str(log), str(copy)).returncode == 0
    for path in (log, copy):
        out = _swarm("replay", "--verify", str(path))
        assert out.returncode == 3, out.stdout + out.stderr
        assert out.stdout.startswith("INCOMPLETE: "), out.stdout
        assert "DIVERGENCE" not in out.stdout
