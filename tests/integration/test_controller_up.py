"""A user's controller in `swarm up`: real processes (lockstep) give `swarm sim`'s poses bit for
bit, and the run's log verifies with the controller's commands recomputed from it."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from bus.session import free_port
from runlog.logfile import read_log, read_metadata
from runlog.readback import logged_messages
from swarm.config.model import load_config
from swarm.config.ros2 import PlantKind
from swarm.sim.run import simulate
from swarm.sim.trajectory import Trajectory
from swarm.wire.messages import WheelCommand

from .conftest import CONFIGS, ROOT, UpRun, variant
from .test_ros2 import FleetRun, _moving, fleets, robot_python  # noqa: F401  (the fixtures)
from .test_virtual_robots import run_beside_fleet


def lockstep_equals_sim(cfg_path: Path, out: Path, up_runs: list[UpRun]) -> UpRun:
    """`swarm up` of ``cfg_path`` (lockstep) into ``out``, finished: its poses are `swarm
    sim`'s bit for bit, they moved, and no controller faulted nor deadline was missed."""
    run = UpRun(cfg_path, out)
    up_runs.append(run)
    assert run.finish() == 0, run.output
    traj = Trajectory.load(run.out / "trajectory.npz")
    cfg = load_config(cfg_path)
    ref = simulate(cfg)
    assert traj.poses.shape == ref.poses.shape == (cfg.steps + 1, len(cfg.robots), 3)
    np.testing.assert_array_equal(traj.poses, ref.poses)  # bit for bit
    assert not np.array_equal(traj.poses[-1], traj.poses[0])  # it did move them
    assert "controller_fault" not in run.output and "missed_deadline" not in run.output
    return run


def test_lockstep_with_a_user_controller_equals_swarm_sim_and_its_log_verifies(
        tmp_path: Path, up_runs: list[UpRun]):
    # The example, as a user's own file beside their config (the roles read a copy of the
    # config in the run directory: the file is still found beside the original).
    shutil.copy(ROOT / "examples" / "distance_formation.py", tmp_path / "my_law.py")
    cfg_path = variant(CONFIGS / "distance_formation.toml", tmp_path / "mine.toml",
                       run={"duration": 8.0})
    cfg_path.write_text(cfg_path.read_text().replace(
        "../examples/distance_formation.py:control", "my_law.py:control"))
    cfg = load_config(cfg_path)
    run = lockstep_equals_sim(cfg_path, tmp_path / "run", up_runs)

    meta = read_metadata(run.out / "log.mcap", "swarm.controller")
    assert meta is not None
    assert meta["function"] == "my_law.py:control"
    assert meta["path"] == str((tmp_path / "my_law.py").resolve())
    assert meta["sha256"] == cfg.controller.source.sha256
    verify = subprocess.run([sys.executable, "-m", "launcher.cli", "replay", "--verify",
                             str(run.out / "log.mcap")], cwd=ROOT, capture_output=True,
                            text=True, timeout=300)
    assert verify.returncode == 0, verify.stdout + verify.stderr
    assert f"all {cfg.steps * 4} commands" in verify.stdout
    assert "controller my_law.py:control" in verify.stdout


_FAILS_FOR_ROBOT_2 = '''
def control(robot, neighbours, reference, params):
    if robot.id == 2 and robot.tick >= 50:
        raise ValueError("robot 2 refuses")
    return 10.0, 0.2
'''


def test_a_controller_that_raises_stops_its_robot_and_the_run_says_so(
        tmp_path: Path, up_runs: list[UpRun]):
    (tmp_path / "law.py").write_text(_FAILS_FOR_ROBOT_2, encoding="utf-8")
    cfg_path = variant(CONFIGS / "one_leader.toml", tmp_path / "c.toml", run={"duration": 2.0},
                       tables='[controller]\nfunction = "law.py:control"\n')
    run = UpRun(cfg_path, tmp_path / "run")
    up_runs.append(run)
    assert run.finish() == 0, run.output
    assert "controller_fault 1" in run.output  # the summary's event counts
    traj = Trajectory.load(run.out / "trajectory.npz")
    np.testing.assert_array_equal(traj.poses, simulate(load_config(cfg_path)).poses)
    ids = traj.robot_ids.tolist()
    two, one = ids.index(2), ids.index(1)
    assert (traj.poses[51:, two] == traj.poses[51, two]).all()  # stopped from tick 50 on
    assert not (traj.poses[51:, one] == traj.poses[51, one]).all()  # the others drive on
    info = subprocess.run([sys.executable, "-m", "launcher.cli", "log", "info",
                           str(run.out / "log.mcap")], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    assert ("robot 2: 1 runs of faulty calls, the first at t = 0.500 s: controller "
            "law.py:control raised ValueError: robot 2 refuses") in info.stdout
    verify = subprocess.run([sys.executable, "-m", "launcher.cli", "replay", "--verify",
                             str(run.out / "log.mcap")], cwd=ROOT, capture_output=True,
                            text=True, timeout=300)
    assert verify.returncode == 0, verify.stdout + verify.stderr


def test_realtime_with_a_user_controller_verifies(tmp_path: Path, up_runs: list[UpRun]):
    """Realtime: each agent runs the controller on the latest data at its control rate; every
    command the log holds the inputs of recomputes to the logged one (a realtime publisher
    drops rather than blocks, so some may be unverifiable, never different)."""
    shutil.copy(ROOT / "examples" / "distance_formation.py", tmp_path / "my_law.py")
    cfg_path = variant(CONFIGS / "distance_formation.toml", tmp_path / "rt.toml",
                       run={"duration": 4.0, "mode": "realtime"})
    cfg_path.write_text(cfg_path.read_text().replace(
        "../examples/distance_formation.py:control", "my_law.py:control"))
    run = UpRun(cfg_path, tmp_path / "run")
    up_runs.append(run)
    assert run.finish() == 0, run.output
    verify = subprocess.run([sys.executable, "-m", "launcher.cli", "replay", "--verify",
                             str(run.out / "log.mcap")], cwd=ROOT, capture_output=True,
                            text=True, timeout=300)
    assert verify.returncode in (0, 3), verify.stdout + verify.stderr  # 3: some unverifiable
    assert "DIVERGENCE" not in verify.stdout and "match" in verify.stdout


_CONSTANT = '''
PARAMS = {"u": 5.0, "omega": 0.1}

def control(robot, neighbours, reference, params):
    return params["u"], params["omega"], {"neighbours": len(neighbours)}
'''


def test_real_and_virtual_robots_run_the_user_controller(
        tmp_path: Path, fleets: list[FleetRun], up_runs: list[UpRun],  # noqa: F811
        robot_python: Path):  # noqa: F811
    """The stand-in fleet's three TurtleBots beside nine virtual robots: every agent, of a real
    robot or a virtual one, sends the user controller's (u, ω) (and its extras), and the
    TurtleBots were driven by them."""
    (tmp_path / "law.py").write_text(_CONSTANT, encoding="utf-8")
    text = (CONFIGS / "turtlebots_plus_virtual.toml").read_text()
    text = re.sub(r"(?m)^connect = .*$", f'connect = ["tcp/127.0.0.1:{free_port()}"]', text)
    text = re.sub(r"(?m)^duration = .*$", "duration = 8.0", text)
    path = tmp_path / "tpv.toml"
    path.write_text(text + '\n[controller]\nfunction = "law.py:control"\n')
    cfg = load_config(path)
    real = cfg.robot_ids_on(PlantKind.ROS2)
    run, rep = run_beside_fleet(path, tmp_path, robot_python, fleets, up_runs)
    assert sorted(map(int, rep["robots"])) == real
    for robot, r in rep["robots"].items():
        assert _moving(r["commands"], 0.0), robot
    cmds = [m for m in logged_messages(read_log(run.out / "log.mcap"))
            if isinstance(m, WheelCommand)]
    assert {c.id for c in cmds} == set(cfg.robot_ids)
    assert all((c.u, c.omega) == (5.0, 0.1) for c in cmds)
    assert all([e.name for e in c.extras] == ["neighbours"] for c in cmds)
