"""The shipped learned policy as processes: one agent per robot runs examples/policy.py in
`swarm up`; lockstep gives `swarm sim`'s poses bit for bit and its log verifies, every
command recomputed with the policy; realtime's log verifies too."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from bus.session import free_port
from runlog.logfile import read_metadata
from swarm.config.model import load_config

from .conftest import CONFIGS, ROOT, UpRun, variant
from .test_controller_up import lockstep_equals_sim
from .test_ros2 import FleetRun, _moving, fleets, robot_python  # noqa: F401  (the fixtures)
from .test_virtual_robots import run_beside_fleet


def _policy_config(tmp_path: Path, **run: object) -> Path:
    """configs/policy.toml, shortened, in ``tmp_path``: the controller named by its absolute
    path (its weights are found beside it, as the config's own names them)."""
    path = variant(CONFIGS / "policy.toml", tmp_path / "policy.toml", run=run)
    path.write_text(path.read_text().replace(
        '"../examples/policy.py:control"', f'"{ROOT / "examples" / "policy.py"}:control"'))
    return path


def _verify(run: UpRun) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "launcher.cli", "replay", "--verify",
                           str(run.out / "log.mcap")], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)


def test_lockstep_with_the_policy_equals_swarm_sim_and_its_log_verifies(
        tmp_path: Path, up_runs: list[UpRun]):
    cfg_path = _policy_config(tmp_path, duration=10.0)
    cfg = load_config(cfg_path)
    run = lockstep_equals_sim(cfg_path, tmp_path / "run", up_runs)
    meta = read_metadata(run.out / "log.mcap", "swarm.controller")
    assert meta is not None and meta["path"] == str(ROOT / "examples" / "policy.py")
    verify = _verify(run)
    assert verify.returncode == 0, verify.stdout + verify.stderr
    assert f"all {cfg.steps * 3} commands" in verify.stdout


def test_realtime_with_the_policy_verifies(tmp_path: Path, up_runs: list[UpRun]):
    run = UpRun(_policy_config(tmp_path, duration=4.0, mode="realtime"), tmp_path / "run")
    up_runs.append(run)
    assert run.finish() == 0, run.output
    verify = _verify(run)
    assert verify.returncode in (0, 3), verify.stdout + verify.stderr  # 3: some unverifiable
    assert "DIVERGENCE" not in verify.stdout and "match" in verify.stdout


def test_the_policy_drives_ros2_robots_beside_virtual_ones_and_verifies(
        tmp_path: Path, fleets: list[FleetRun], up_runs: list[UpRun],  # noqa: F811
        robot_python: Path):  # noqa: F811
    """The stand-in fleet's three TurtleBots beside nine virtual robots, every agent running
    the policy unchanged: the TurtleBots were driven, and every command the log holds the
    inputs of recomputes to the logged one."""
    text = (CONFIGS / "turtlebots_plus_virtual.toml").read_text()
    text = re.sub(r"(?m)^connect = .*$", f'connect = ["tcp/127.0.0.1:{free_port()}"]', text)
    text = re.sub(r"(?m)^duration = .*$", "duration = 6.0", text)
    path = tmp_path / "tpv.toml"
    path.write_text(text + f'\n[controller]\nfunction = "{ROOT / "examples" / "policy.py"}'
                    ':control"\n[controller.params]\n'
                    'weights = "../configs/policy_weights.json"\nneighbours = 2\n')
    run, rep = run_beside_fleet(path, tmp_path, robot_python, fleets, up_runs)
    assert sorted(map(int, rep["robots"])) == [1, 2, 3]
    for robot, r in rep["robots"].items():
        assert _moving(r["commands"], 0.0), robot
    assert "controller_fault" not in run.output
    verify = _verify(run)
    assert verify.returncode in (0, 3), verify.stdout + verify.stderr  # 3: some unverifiable
    assert "DIVERGENCE" not in verify.stdout and "match" in verify.stdout
