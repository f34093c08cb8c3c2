"""`swarm up` driving ROS 2 robots over rmw_zenoh: a stand-in fleet (tests/fleet, ROBOTIS's
zenoh-ros2-sdk on its own Zenoh router) plays three TurtleBots; every role is a real process.

Times are CLOCK_MONOTONIC, shared by every process on the host: the fleet stamps each
command it receives and each fault it injects, the test each kill. Every wait is on a line
printed, a tick seen on the run's keys, or a process's end.
"""

from __future__ import annotations

import json
import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import psutil
import pytest
import zenoh

from bus.session import free_port
from swarm.analysis.metrics import summarize
from swarm.config.model import load_config
from swarm.sim.trajectory import Trajectory
from swarm.wire.codec import encode
from swarm.wire.messages import WheelCommand

from .conftest import CONFIGS, ROOT, UpRun

CMD_TIMEOUT = 0.25  # configs/turtlebots.toml's realtime.cmd_timeout


class FleetRun:
    """The stand-in fleet as a process: its lines, its stdin commands, its report."""

    def __init__(self, config: Path, tmp: Path, port: int) -> None:
        self.port = port
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.report_path = tmp / "fleet.json"
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "tests.fleet", str(config), "--listen", self.endpoint,
             "--report", str(self.report_path)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            cwd=ROOT)
        self.lines: list[str] = []
        self._q: queue.SimpleQueue[str | None] = queue.SimpleQueue()
        threading.Thread(target=self._pump, daemon=True).start()
        self.wait_for(r"^fleet: \d+ robots on")

    def _pump(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self._q.put(line.rstrip("\n"))
        self._q.put(None)

    def wait_for(self, pattern: str, timeout: float = 60.0) -> str:
        until = time.monotonic() + timeout
        while True:
            try:
                line = self._q.get(timeout=max(0.01, until - time.monotonic()))
            except queue.Empty:
                pytest.fail(f"fleet: no {pattern!r} in {timeout} s:\n" + "\n".join(self.lines))
            if line is None:
                self._q.put(None)
                pytest.fail(f"fleet ended before {pattern!r}:\n" + "\n".join(self.lines))
            self.lines.append(line)
            if re.search(pattern, line):
                return line

    def send(self, command: str) -> float:
        """Inject a fault; the monotonic time it took effect."""
        assert self.proc.stdin is not None
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()
        return float(self.wait_for(rf"^fleet: {command} at ").rsplit(" ", 1)[1])

    def await_zero(self, robot: int, timeout: float = 10.0) -> None:
        """Until robot ``robot`` is next sent zero velocity."""
        assert self.proc.stdin is not None
        self.proc.stdin.write(f"zero {robot}\n")
        self.proc.stdin.flush()
        self.wait_for(rf"^fleet: robot {robot} zero at ", timeout)

    def finish(self) -> dict[str, Any]:
        self.proc.send_signal(signal.SIGTERM)
        self.proc.wait(timeout=30)
        while (line := self._q.get()) is not None:
            self.lines.append(line)
        return json.loads(self.report_path.read_text())


@pytest.fixture
def fleets() -> Any:
    started: list[FleetRun] = []
    yield started
    for f in started:
        if f.proc.poll() is None:
            f.proc.kill()
            f.proc.wait()


def _config(tmp: Path, fleet_port: int, duration: float, extra: str = "") -> Path:
    """configs/turtlebots.toml on the fleet's router, for ``duration`` s."""
    text = (CONFIGS / "turtlebots.toml").read_text()
    text = re.sub(r"(?m)^connect = .*$", f'connect = ["tcp/127.0.0.1:{fleet_port}"]', text)
    text = re.sub(r"(?m)^duration = .*$", f"duration = {duration}", text)
    path = tmp / "tb.toml"
    path.write_text(text + extra)
    load_config(path)
    return path


def _fleet_and_config(tmp: Path, fleets: list[FleetRun], duration: float,
                      extra: str = "") -> tuple[FleetRun, Path]:
    port = free_port()
    path = _config(tmp, port, duration, extra)
    fleet = FleetRun(path, tmp, port)
    fleets.append(fleet)
    return fleet, path


def _first_zero_after(commands: list[list[float]], t0: float) -> float:
    """When the first zero velocity after t0 arrived; every command after it is zero too."""
    after = [(t, v, w) for t, v, w in commands if t >= t0]
    k = next((k for k, (_, v, w) in enumerate(after) if v == w == 0.0), None)
    assert k is not None, f"no zero command after {t0}"
    assert all(v == w == 0.0 for _, v, w in after[k:]), "driven again after its zero"
    return after[k][0]


def _moving(commands: list[list[float]], t0: float) -> bool:
    return any(v != 0.0 or w != 0.0 for t, v, w in commands if t >= t0)


def _pid_of(launcher: int, module: str, rid: int | None = None) -> int:
    for p in psutil.Process(launcher).children(recursive=True):
        cmd = p.cmdline()
        if "-m" in cmd and cmd[cmd.index("-m") + 1] == module and (
                rid is None or cmd[cmd.index("--id") + 1] == str(rid)):
            return p.pid
    raise AssertionError(f"no {module} process under {launcher}")


def test_swarm_up_drives_the_fleet_into_formation(tmp_path: Path, fleets: list[FleetRun],
                                                  up_runs: list[UpRun]):
    fleet, cfg_path = _fleet_and_config(tmp_path, fleets, duration=20.0)
    cfg = load_config(cfg_path)
    run = UpRun(cfg_path, tmp_path / "run")
    up_runs.append(run)
    run.wait_for(r"^all \d+ roles live")
    run.wait_tick(40)
    # What the bridge declares on the robots' router, as the SDK's `ros2 topic` sees it.
    listing = subprocess.run(
        ["zenoh-ros2", "--router", f"127.0.0.1:{fleet.port}", "--no-daemon", "--timeout", "2",
         "topic", "info", "-v", "/robot1/cmd_vel"], capture_output=True, text=True, timeout=60)
    print(listing.stdout)
    assert "Node name: swarm_bridge" in listing.stdout, listing.stdout + listing.stderr
    assert "Node name: swarm_bridge_guard" in listing.stdout
    assert "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a" in (
        listing.stdout)
    assert run.finish() == 0, run.output
    rep = fleet.finish()
    print("\n".join(fleet.lines[-5:]))
    p = cfg.potential
    assert rep["min_distance"] > p.c
    for pair, d in rep["final_distances"].items():
        assert abs(d - p.r_d) <= p.band_halfwidth, (pair, d)
    for robot, r in rep["robots"].items():
        assert r["last_command"] == [0.0, 0.0], robot
        assert _moving(r["commands"], 0.0), robot
    s = summarize(Trajectory.load(run.out / "trajectory.npz"))
    assert s.settle_time is not None and s.min_distance > s.c, run.output
    info = subprocess.run([sys.executable, "-m", "launcher.cli", "log", "info",
                           str(run.out / "log.mcap")], capture_output=True, text=True, cwd=ROOT)
    assert info.returncode == 0, info.stderr
    assert "/events/plant" in info.stdout and "summary:" in info.stdout


def test_pose_jump_pose_loss_and_agent_kill_each_stop_their_robot(
        tmp_path: Path, fleets: list[FleetRun], up_runs: list[UpRun]):
    fleet, cfg_path = _fleet_and_config(tmp_path, fleets, duration=60.0)
    run = UpRun(cfg_path, tmp_path / "run", "--no-record")
    up_runs.append(run)
    run.wait_for(r"^all \d+ roles live")
    run.wait_tick(40)
    t_jump = fleet.send("jump 3 0.5")      # a mocap glitch: 50 cm in one sample
    fleet.await_zero(3)
    t_stop = fleet.send("stop 2")          # robot 2's odometry stops
    fleet.await_zero(2)
    agent = _pid_of(run.proc.pid, "agents", 1)
    t_kill = time.monotonic()
    os.kill(agent, signal.SIGKILL)
    fleet.await_zero(1)
    run.proc.send_signal(signal.SIGINT)
    run.finish()
    rep = fleet.finish()
    robots = rep["robots"]
    delays = {
        "pose jump (robot 3)": _first_zero_after(robots["3"]["commands"], t_jump) - t_jump,
        # stale only cmd_timeout after its last pose: zero within cmd_timeout of that
        "pose stream stopped (robot 2)":
            _first_zero_after(robots["2"]["commands"], t_stop) - t_stop - CMD_TIMEOUT,
        "agent 1 killed": _first_zero_after(robots["1"]["commands"], t_kill) - t_kill,
    }
    print({k: round(v, 4) for k, v in delays.items()})
    for what, delay in delays.items():
        assert delay <= CMD_TIMEOUT, (what, delay)
    # Until its own fault, each robot was driven; robot 1 was still driven after robot 3 and
    # robot 2 had stopped (the others go on).
    assert _moving([c for c in robots["1"]["commands"] if c[0] < t_kill], t_stop)


@pytest.mark.parametrize("victim", ["swarm up", "world"])
def test_kill_9_stops_every_robot(victim: str, tmp_path: Path, fleets: list[FleetRun],
                                  up_runs: list[UpRun]):
    """SIGKILL of `swarm up`: the world's death signal (SIGTERM) lets it send the zeros.
    SIGKILL of the world itself: its guard sees its pipe close and sends them."""
    fleet, cfg_path = _fleet_and_config(tmp_path, fleets, duration=60.0)
    run = UpRun(cfg_path, tmp_path / "run", "--no-record")
    up_runs.append(run)
    run.wait_for(r"^all \d+ roles live")
    run.wait_tick(40)
    world = psutil.Process(_pid_of(run.proc.pid, "simworld"))
    guard = psutil.Process(_pid_of(world.pid, "bus.ros2_guard"))
    t_kill = time.monotonic()
    os.kill(run.proc.pid if victim == "swarm up" else world.pid, signal.SIGKILL)
    _, alive = psutil.wait_procs([world, guard], timeout=30)
    assert not alive, alive
    run.finish()
    rep = fleet.finish()
    delays = {i: _first_zero_after(r["commands"], t_kill) - t_kill
              for i, r in rep["robots"].items()}
    print(victim, {i: round(d, 4) for i, d in delays.items()})
    for i, r in rep["robots"].items():
        assert _moving([c for c in r["commands"] if c[0] < t_kill], 0.0), i
        assert r["last_command"] == [0.0, 0.0], i
        assert delays[i] <= CMD_TIMEOUT, (i, delays[i])


def test_a_robot_without_pose_keeps_the_run_from_starting(tmp_path: Path,
                                                          fleets: list[FleetRun]):
    fleet, cfg_path = _fleet_and_config(tmp_path, fleets, duration=10.0)
    text = cfg_path.read_text().replace(
        "[[leaders]]", "[[robots]]\nid = 4\nstart = [300.0, 0.0, 0.0]\n\n[[leaders]]", 1)
    cfg_path.write_text(text + "pose_timeout = 2.0\n")
    done = subprocess.run([sys.executable, "-m", "launcher.cli", "up", str(cfg_path), "--out",
                           str(tmp_path / "run"), "--no-progress"], capture_output=True,
                          text=True, cwd=ROOT, timeout=120)
    assert done.returncode != 0
    world_log = (tmp_path / "run" / "roles" / "world.log").read_text()
    lines = [ln for ln in world_log.splitlines() if ln.startswith("error:")]
    assert lines == ["error: world: robot 4: no pose on /robot4/odom (nav_msgs/msg/Odometry, "
                     "Zenoh key 0/robot4/odom/nav_msgs::msg::dds_::Odometry_/RIHS01_3cc97dc7fb"
                     "7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0) from "
                     f"tcp/127.0.0.1:{fleet.port} within 2 s"], world_log
    assert "error: world (pid" in done.stderr and f"  {lines[0]}" in done.stderr, done.stderr
    rep = fleet.finish()
    assert all(not r["commands"] or not _moving(r["commands"], 0.0)
               for r in rep["robots"].values())


def test_nothing_crosses_between_the_robots_router_and_the_run(
        tmp_path: Path, fleets: list[FleetRun], up_runs: list[UpRun]):
    fleet, cfg_path = _fleet_and_config(tmp_path, fleets, duration=60.0)
    run = UpRun(cfg_path, tmp_path / "run", "--no-record")
    up_runs.append(run)
    run.wait_for(r"^all \d+ roles live")
    run.wait_tick(20)
    # On the robots' router: everything routed there, and a forger of the run's keys.
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([fleet.endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    seen_robots_side: set[str] = set()
    heard_in_run: list[bytes] = []
    marker = 3.0517578125e-05  # 2**-15 rad/s: no agent computes it exactly
    forged = encode(WheelCommand(id=1, tick=100, t=5.0, w_left=marker, w_right=-marker,
                                 u=0.0, omega=0.0, theta_d=0.0, neighbours=[]))
    with zenoh.open(conf) as robots_side:
        watch = robots_side.declare_subscriber(
            "**", lambda s: seen_robots_side.add(str(s.key_expr)))
        in_run = run.session.declare_subscriber(
            f"swarm/{run.run_id}/**", lambda s: heard_in_run.append(s.payload.to_bytes()))
        run.wait_tick(40)
        for _ in range(20):
            robots_side.put(run.keys.cmd(1), forged)
            robots_side.put(run.keys.state(2), forged)
        # `**` matches every key but the verbatim `@...` chunks: rmw_zenoh's graph is asked
        # for by name.
        graph = {str(r.ok.key_expr) for r in robots_side.liveliness().get("@ros2_lv/**")
                 if r.ok}
        other_tokens = {str(r.ok.key_expr) for r in robots_side.liveliness().get("**") if r.ok}
        run.wait_tick(80)  # the forged puts, had they been routed, are long delivered
        watch.undeclare()
        in_run.undeclare()
    run.proc.send_signal(signal.SIGINT)
    run.finish()
    fleet.finish()
    assert heard_in_run, "the observer heard the run"
    assert not [p for p in heard_in_run if json.loads(p).get("w_left") == marker]
    ros_keys = {k for k in seen_robots_side if not k.startswith("swarm/")}
    assert ros_keys and all(k.startswith("0/robot") for k in ros_keys), ros_keys
    # Only the forger's own puts are under swarm/ there: the run declared nothing there.
    assert {k for k in seen_robots_side if k.startswith("swarm/")} <= {run.keys.cmd(1),
                                                                      run.keys.state(2)}
    assert graph and all(t.startswith("@ros2_lv/0/") for t in graph), graph
    assert any("/swarm_bridge/" in t for t in graph)
    assert not other_tokens, other_tokens  # no liveliness token of the run there
