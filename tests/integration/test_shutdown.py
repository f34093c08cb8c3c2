"""No role outlives `swarm up`: interrupted, it stops them all; killed, the kernel does."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import psutil
import pytest

from ..conftest import CONFIGS
from .conftest import UpRun, variant


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_no_orphan_when_launcher_is_stopped(tmp_path: Path, up_runs: list[UpRun], sig: int):
    cfg = variant(CONFIGS / "two_leaders.toml", tmp_path / "c.toml", run={"duration": 600.0})
    run = UpRun(cfg, tmp_path / "run")
    up_runs.append(run)
    run.wait_for(r"^all 6 roles live")
    run.wait_tick(100)
    children = psutil.Process(run.proc.pid).children(recursive=True)
    assert len(children) >= 6
    run.proc.send_signal(sig)
    code = run.finish(timeout=60)
    assert code == (130 if sig == signal.SIGINT else -signal.SIGKILL), run.output
    _, alive = psutil.wait_procs(children, timeout=20)
    assert not alive, [p.cmdline() for p in alive]
    if sig == signal.SIGINT:
        assert "interrupted: stopping every role" in run.output
        # The recorder was stopped cleanly too: its log is finished, nothing lost.
        info = subprocess.run([sys.executable, "-m", "launcher.cli", "log", "info",
                               str(run.out / "log.mcap")], capture_output=True, text=True)
        assert info.returncode == 0 and "finished: yes" in info.stdout, info.stdout + info.stderr
