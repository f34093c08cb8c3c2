"""swarmlab's edges: a log read back is the run that wrote it, bad input is one line of the
right error, and the package loads nothing it does not need (no pyplot, no Zenoh)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import swarmlab as sl
from tests.runlog.conftest import Scenario

ROOT = Path(__file__).resolve().parents[2]


def test_a_log_reads_back_as_its_run(good_log: Path, scenario: Scenario):
    run = sl.read(good_log)
    assert run.source == good_log and run.directory is None
    assert np.array_equal(run.trajectory.poses, scenario.traj.poses)
    assert run.summary.robots == 3 and str(run).startswith("3 robots, 1.5 s simulated")


def test_bad_input_is_one_line_of_the_right_error(tmp_path: Path):
    (tmp_path / "x.npz").write_bytes(b"PK\x03\x04 not a zip")
    with pytest.raises(sl.RunError, match=r"x.npz: not a trajectory .npz") as err:
        sl.read(tmp_path / "x.npz")
    assert "\n" not in str(err.value)
    with pytest.raises(sl.ConfigError) as bad:
        sl.load(ROOT / "configs/one_leader.toml", set=["formation.k_a=1", "formation.k_a=2"])
    assert bad.value.problems == ["--set formation.k_a: set twice (by --set, --seed or "
                                  "--duration)"]
    with pytest.raises(TypeError, match=r"Config\.updated"):
        sl.sim(sl.load(ROOT / "configs/one_leader.toml"), seed=3)
    with pytest.raises(sl.FigureError, match="'furlong': not a length unit"):
        sl.plot(sl.sim(ROOT / "configs/one_leader.toml", duration=0.1), unit="furlong")


def test_importing_it_selects_no_backend_and_loads_no_zenoh():
    code = ("import sys, swarmlab\n"
            "print('matplotlib.pyplot' in sys.modules, 'zenoh' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False", "False"]
