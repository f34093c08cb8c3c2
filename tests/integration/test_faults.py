"""Faults declared in the config, in a real realtime run: injected, logged, and their effect
visible in the log (a partition: no neighbour across it while it lasts)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from runlog.logfile import read_log
from runlog.readback import logged_messages
from swarm.wire.messages import WheelCommand

from ..conftest import CONFIGS, ROOT
from .conftest import UpRun, variant

FAULTS = """
[realtime]
time_scale = 2.0

[[faults]]
at = 1.0
kind = "pause"
target = "agent:2"
duration = 1.0

[[faults]]
at = 4.0
kind = "partition"
duration = 3.0
groups = [[1, 2], [3]]

[[faults]]
at = 8.0
kind = "drop"
target = "agent:3"
duration = 1.0
keys = ["pose"]
"""


def test_declared_faults_are_injected_logged_and_have_their_effect(
        tmp_path: Path, up_runs: list[UpRun]):
    cfg_path = variant(CONFIGS / "two_leaders.toml", tmp_path / "f.toml",
                       run={"duration": 11.0, "mode": "realtime"}, tables=FAULTS)
    run = UpRun(cfg_path, tmp_path / "run")
    up_runs.append(run)
    assert run.finish() == 0, run.output
    info = subprocess.run([sys.executable, "-m", "launcher.cli", "log", "info",
                           str(run.out / "log.mcap")], capture_output=True, text=True, cwd=ROOT)
    assert info.returncode == 0, info.stderr
    for line in ("launcher 0: fault 0 pause starts: agent:2", "launcher 0: fault 0 pause ends",
                 "agent 1: fault 1 partition starts: 1,2 | 3, t = 4 to 7 s",
                 "agent 3: fault 1 partition ends", "agent 3: fault 2 drop starts: 1 of pose"):
        assert line in info.stdout, info.stdout
    # Each fault beside its effect: the paused agent's robot stopped for stale commands.
    assert re.search(r"^  faults\[0\] pause agent:2 \(t = 1 to 2 s\): .*\d+ stale_command "
                     r"\(robot 2\)", info.stdout, re.M), info.stdout
    log = read_log(run.out / "log.mcap", keep=lambda t: t.endswith("/cmd"))
    cmds = [m for m in logged_messages(log) if isinstance(m, WheelCommand)]

    def across(lo: float, hi: float) -> set[tuple[int, int]]:
        """(robot, neighbour) pairs across the partition in commands of [lo, hi)."""
        return {(c.id, j) for c in cmds if lo <= c.t < hi for j in c.neighbours
                if (c.id == 3) != (j == 3)}

    assert across(3.0, 4.0)  # the triangle is bonded before the cut...
    # ... none across it while it lasts (once the last poses age out: peer_timeout 0.5 s)...
    assert not across(4.6, 7.0)
    assert across(8.0 - 0.5, 8.0)  # ... and bonded again after it


def test_the_faults_demo_recovers_from_every_kind(tmp_path: Path, up_runs: list[UpRun]):
    """configs/faults_demo.toml as shipped: each kind injected at its time and logged, the
    killed agent restarted and back, no role failed, the log finished and whole."""
    run = UpRun(CONFIGS / "faults_demo.toml", tmp_path / "run")
    up_runs.append(run)
    assert run.finish() == 0, run.output
    info = subprocess.run([sys.executable, "-m", "launcher.cli", "log", "info",
                           str(run.out / "log.mcap")], capture_output=True, text=True, cwd=ROOT)
    for line in ("fault 0 drop starts", "fault 0 drop ends", "fault 1 delay starts",
                 "fault 1 delay ends", "fault 2 partition starts", "fault 2 partition ends",
                 "fault 3 pause starts", "fault 3 pause ends", "fault 4 kill: agent:3",
                 "robot_lost robot 3", "robot_rejoined robot 3, back after"):
        assert line in info.stdout, info.stdout
    assert "finished: yes" in info.stdout and "stopped by end of run" in info.stdout
    assert not any(ln.startswith("error:") for ln in run.lines), run.output
