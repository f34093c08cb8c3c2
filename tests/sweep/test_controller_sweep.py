"""A sweep of a user controller's parameters, started from another directory than its config's:
every point finds the controller file beside the config, and each row is that point's run."""

from __future__ import annotations

import csv
import subprocess
import sys
import tomllib
from pathlib import Path

from swarm.analysis.metrics import summarize
from swarm.config.model import parse_config
from swarm.sim.run import simulate

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "distance_formation.toml"


def test_a_sweep_of_controller_params_runs_the_controller_beside_the_config(tmp_path: Path):
    done = subprocess.run([sys.executable, "-m", "launcher.cli", "sweep", str(CONFIG),
                           "--set", "controller.params.gain=1e-4,4e-4", "--set",
                           "run.duration=5", "-o", str(tmp_path / "out"), "--jobs", "1",
                           "--no-progress"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    with (tmp_path / "out" / "sweep.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["controller.params.gain"] for r in rows] == ["0.0001", "0.0004"]
    # Each row is its own point's run: the gain changed the run, as the sim of that point says.
    assert rows[0]["min_distance"] != rows[1]["min_distance"]
    doc = tomllib.loads(CONFIG.read_text())
    doc["controller"]["params"]["gain"], doc["run"]["duration"] = 4e-4, 5.0
    cfg = parse_config(doc, CONFIG.parent)
    assert float(rows[1]["min_distance"]) == summarize(simulate(cfg)).min_distance
