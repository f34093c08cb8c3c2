"""The recorder inside a real `swarm up`: the log is finished, complete and verifiable."""

from __future__ import annotations

import subprocess
from pathlib import Path

from runlog.logfile import read_log
from runlog.readback import config_of, trajectory_of
from runlog.topics import trajectory_topic
from swarm.analysis.metrics import format_summary, summarize
from swarm.config.model import load_config

from ..conftest import CONFIGS, ROOT, SWARM
from .conftest import UpRun, variant


def test_lockstep_run_log_is_finished_complete_and_verifies(tmp_path: Path,
                                                            up_runs: list[UpRun]):
    cfg_path = variant(CONFIGS / "two_leaders.toml", tmp_path / "short.toml",
                       run={"duration": 2.0})
    run = UpRun(cfg_path, tmp_path / "run")
    up_runs.append(run)
    assert run.finish() == 0, run.output
    log_path = run.out / "log.mcap"
    cfg = load_config(cfg_path)

    log = read_log(log_path)
    assert log.finished, log.truncated
    assert log.metadata["swarm.recording"]["run_id"] == run.run_id
    assert log.attachment("config.toml") == cfg_path.read_bytes()
    ticks = cfg.steps + 1
    for i in cfg.robot_ids:
        assert log.counts[f"robot/{i}/state"] == ticks
        assert log.counts[f"robot/{i}/cmd"] >= cfg.steps
    assert log.counts["/tf"] == ticks
    assert log.counts.get("/diagnostics/malformed", 0) == 0

    # The summary from the log is the launcher's own.
    traj = trajectory_of(read_log(log_path, keep=trajectory_topic), config_of(log))
    assert format_summary(summarize(traj)) in run.output

    verify = subprocess.run([*SWARM, "replay", str(log_path), "--verify"], capture_output=True,
                            text=True, cwd=ROOT, timeout=300)
    assert verify.returncode == 0, verify.stdout + verify.stderr
    assert "match in every field" in verify.stdout
