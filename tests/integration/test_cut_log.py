"""A recorder killed mid-run leaves a log that ``--verify`` calls INCOMPLETE, exit 3, never a
divergence — the log itself and ``swarm log recover``'s copy of it (issue 28, finding 3)."""

from __future__ import annotations

import signal
from pathlib import Path

import psutil
import pytest

from ..conftest import CONFIGS, swarm
from .conftest import UpRun, variant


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
    assert swarm("log", "recover", str(log), str(copy)).returncode == 0
    for path in (log, copy):
        out = swarm("replay", "--verify", str(path))
        assert out.returncode == 3, out.stdout + out.stderr
        assert out.stdout.startswith("INCOMPLETE: "), out.stdout
        assert "DIVERGENCE" not in out.stdout
