"""Identical lockstep runs give logs of identical content counts: nothing of the run follows
the world's final clock (no second reference for the last tick, no late agent status), and
no member is seen leaving the run (the world's router stays up until the recorder is done)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from runlog.logfile import read_log
from swarm.config.model import load_config

from ..conftest import CONFIGS, ROOT
from .conftest import variant

RUNS = 3


def _counts(cfg_path: Path, out: Path) -> dict[str, int]:
    done = subprocess.run([sys.executable, "-m", "launcher.cli", "up", str(cfg_path), "--out",
                           str(out), "--no-progress"], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    log = read_log(out / "log.mcap")
    assert log.finished
    return dict(log.counts)


def test_identical_runs_give_logs_of_identical_counts(tmp_path: Path):
    cfg_path = variant(CONFIGS / "two_leaders.toml", tmp_path / "short.toml",
                       run={"duration": 1.0})
    cfg = load_config(cfg_path)
    runs = [_counts(cfg_path, tmp_path / f"run{n}") for n in range(RUNS)]
    members = 1 + 1 + len(cfg.robots) + 1 + 1  # recorder, leader, agents, world, launcher
    for counts in runs:
        assert counts["/diagnostics/liveliness"] == members, counts  # each joining, once
        assert all(counts[f"leader/{lv.id}/ref"] == cfg.steps + 1 for lv in cfg.leaders), counts
        assert counts["world/clock"] == cfg.steps + 2, counts  # every tick's, and the final
        # The last tick's commands too (routed to the recorder around the final clock).
        assert all(counts[f"robot/{i}/cmd"] == cfg.steps + 1 for i in cfg.robot_ids), counts
    assert runs[1:] == runs[:-1], runs
