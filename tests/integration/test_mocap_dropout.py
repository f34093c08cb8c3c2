"""Motion capture as labs see it: `swarm up` drives the stand-in fleet (tests/fleet) from
PoseStamped poses in one shared frame, as a mocap driver gives them; the fleet drops a rigid
body's poses for 100 ms and 200 ms (both under ``cmd_timeout``, the only limit for odometry)
and then sends them again. Every role is a real process; times are CLOCK_MONOTONIC, which
the fleet stamps each command and each fault with."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from bus.session import free_port
from swarm.config.model import load_config

from ..conftest import CONFIGS, ROOT
from .conftest import UpRun
from .test_ros2 import FleetRun, _first_zero_after, fleets, robot_python  # noqa: F401  (the fixtures)

TICK = 0.05  # configs/turtlebots.toml's run.dt: a loss is acted on at the next tick


def _mocap_config(tmp: Path, port: int) -> Path:
    """configs/turtlebots.toml with motion capture: PoseStamped on /robotN/pose, one frame."""
    text = (CONFIGS / "turtlebots.toml").read_text()
    text = re.sub(r"(?m)^connect = .*$", f'connect = ["tcp/127.0.0.1:{port}"]', text)
    text = re.sub(r"(?m)^duration = .*$", "duration = 15.0", text)
    text = re.sub(r'(?m)^pose = "odom".*$', 'pose = "pose"', text)
    text = re.sub(r'(?m)^frame = "start".*$', "", text)
    path = tmp / "mocap.toml"
    path.write_text(text)
    r = load_config(path).ros2
    assert r.pose.ros_type == "geometry_msgs/msg/PoseStamped" and r.pose_frame == "shared"
    return path


def _stopped_during(commands: list[list[float]], t_drop: float, t_back: float) -> float:
    """Driven when the dropout began, sent zero during it (or within a tick of its end),
    driven again after: when the zero came, after the dropout's start. (Earlier zeros may be
    the stand-in's own stalls on a loaded host: its stream held up longer than the limit.)"""
    before = [(v, w) for t, v, w in commands if t < t_drop]
    assert before and before[-1] != (0.0, 0.0), "not driven when the dropout began"
    zeros = [t for t, v, w in commands if t_drop <= t <= t_back + TICK and v == w == 0.0]
    assert zeros, f"never stopped during the {t_back - t_drop:.3f} s dropout"
    assert any((v, w) != (0.0, 0.0) for t, v, w in commands if t > t_back), "not resumed"
    return zeros[0] - t_drop


@pytest.mark.slow
def test_a_brief_mocap_dropout_stops_the_robot_and_it_resumes(
        tmp_path: Path, fleets: list[FleetRun], up_runs: list[UpRun],  # noqa: F811
        robot_python: Path):  # noqa: F811
    port = free_port()
    path = _mocap_config(tmp_path, port)
    fleet = FleetRun(path, tmp_path, robot_python)
    fleets.append(fleet)
    run = UpRun(path, tmp_path / "run")
    up_runs.append(run)
    run.wait_for(r"^all \d+ roles live")
    run.wait_tick(40)
    dropouts = {}
    for robot, seconds in ((2, 0.15), (3, 0.2)):  # a tick (50 ms) falls in each
        t_drop = fleet.send(f"drop {robot} {seconds}")
        back = fleet.wait_for(rf"^fleet: robot {robot}: poses back at ")
        dropouts[robot] = (t_drop, float(back.rsplit(" ", 1)[1]))
    t_jump = fleet.send("jump 1 0.5")  # a rigid body swapped: stopped for good, as before
    fleet.await_zero(1)
    assert run.finish() == 0, run.output
    rep = fleet.finish()
    robots = rep["robots"]
    delays = {robot: _stopped_during(robots[str(robot)]["commands"], *span)
              for robot, span in dropouts.items()}
    jump = _first_zero_after(robots["1"]["commands"], t_jump) - t_jump
    print({f"dropout robot {r}": round(d, 4) for r, d in delays.items()},
          {"jump robot 1": round(jump, 4)})
    info = subprocess.run([sys.executable, "-m", "launcher.cli", "log", "info",
                           str(run.out / "log.mcap")], capture_output=True, text=True, cwd=ROOT)
    assert info.returncode == 0, info.stderr
    incidents = [ln.split(": ", 1)[1] for ln in info.stdout.splitlines()
                 if re.match(r"\s+t = .* world 0: ", ln)]
    print("\n".join(incidents))
    for robot in dropouts:
        assert f"stale_pose robot {robot}" in incidents, incidents
        assert any(ln.startswith(f"pose_returned robot {robot}, back after ") for ln in incidents)
