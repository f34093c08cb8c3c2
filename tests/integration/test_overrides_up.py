"""`swarm up --set/--seed/--duration`: every role runs the overridden config (the lockstep run
equals `swarm sim` with the same overrides, bit for bit), and the log and the .npz say what
was set; `swarm log info` and `--verify` read them back from the run directory."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from runlog.logfile import read_log
from runlog.readback import config_of, overrides_in
from swarm.sim.trajectory import Trajectory

from .conftest import CONFIGS, ROOT

pytestmark = pytest.mark.slow
SET = ["--set", "formation.k_a=1", "--seed", "4", "--duration", "0.6"]


def _swarm(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "launcher.cli", *args], capture_output=True,
                          text=True, cwd=ROOT, timeout=300)


def test_up_with_overrides_equals_sim_with_them_and_records_them(tmp_path: Path):
    run = tmp_path / "run"
    up = _swarm("up", str(CONFIGS / "one_leader.toml"), *SET, "--out", str(run),
                "--no-progress")
    assert up.returncode == 0, up.stdout + up.stderr
    sim = _swarm("sim", str(CONFIGS / "one_leader.toml"), *SET, "-o", str(tmp_path / "s.npz"),
                 "--no-progress")
    assert sim.returncode == 0, sim.stderr
    a, b = Trajectory.load(run / "trajectory.npz"), Trajectory.load(tmp_path / "s.npz")
    assert np.array_equal(a.poses, b.poses) and len(a.t) == 61
    texts = ("formation.k_a=1", "run.seed=4", "run.duration=0.6")
    assert a.overrides == b.overrides == texts
    log = read_log(run)
    assert overrides_in(log) == list(texts)
    cfg = config_of(log)
    assert (cfg.formation.k_a, cfg.run.seed, cfg.run.duration) == (1, 4, 0.6)
    info = _swarm("log", "info", str(run))
    assert info.returncode == 0, info.stderr
    assert ("set on the command line (on top of the TOML): --set formation.k_a=1 --set "
            "run.seed=4 --set run.duration=0.6") in info.stdout
    verify = _swarm("replay", "--verify", str(run))
    assert verify.returncode == 0 and verify.stdout.startswith("all 180 commands"), verify.stdout
