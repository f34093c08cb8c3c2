"""`swarm up` driving ROS 2 robots over rmw_zenoh: a stand-in fleet (tests/fleet: Jazzy
TurtleBot 3 nodes written from their sources, on eclipse-zenoh 1.6.2 in an environment of their
own, with a central router or a router per robot) plays three TurtleBots; every role is a
real process.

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

import msgspec
import psutil
import pytest
import zenoh

from bus.session import free_port
from runlog.logfile import read_log
from swarm.analysis.metrics import summarize
from swarm.config.model import load_config
from swarm.sim.trajectory import Trajectory
from swarm.wire.codec import encode
from swarm.wire.messages import WheelCommand
from tests.fleet import robot_env

from ..conftest import CONFIGS, ROOT
from .conftest import UpRun

CMD_TIMEOUT = 0.25  # configs/turtlebots.toml's realtime.cmd_timeout


class FleetRun:
    """The stand-in fleet as a process: its lines, its stdin commands, its report."""

    def __init__(self, config: Path, tmp: Path, python: Path, *args: str) -> None:
        self.endpoints = load_config(config).ros2.connect
        self.endpoint = self.endpoints[0]
        self.port = int(self.endpoint.rsplit(":", 1)[1])
        self.report_path = tmp / "fleet.json"
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "tests.fleet", str(config), "--python", str(python),
             "--report", str(self.report_path), *args],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            cwd=ROOT)
        self.lines: list[str] = []
        self._q: queue.SimpleQueue[str | None] = queue.SimpleQueue()
        threading.Thread(target=self._pump, daemon=True).start()
        self.wait_for(r"^fleet: \d+ robots, ", timeout=180.0)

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
        """Inject a fault (``VERB ID [ARGS]``); the monotonic time it took effect."""
        assert self.proc.stdin is not None
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()
        verb, robot, *rest = command.split()
        said = " ".join([verb, *rest])
        return float(self.wait_for(rf"^fleet: robot {robot}: {said} at ").rsplit(" ", 1)[1])

    def await_zero(self, robot: int, timeout: float = 10.0) -> None:
        """Until robot ``robot`` is next sent zero velocity."""
        assert self.proc.stdin is not None
        self.proc.stdin.write(f"zero {robot}\n")
        self.proc.stdin.flush()
        self.wait_for(rf"^fleet: robot {robot}: zero at ", timeout)

    def finish(self) -> dict[str, Any]:
        self.proc.send_signal(signal.SIGTERM)
        self.proc.wait(timeout=60)
        while (line := self._q.get()) is not None:
            self.lines.append(line)
        return json.loads(self.report_path.read_text())


@pytest.fixture(scope="session")
def robot_python(request: pytest.FixtureRequest,
                 tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The robots' side's interpreter: eclipse-zenoh 1.6.2 (Jazzy's rmw_zenoh's), made once
    and kept in pytest's cache (made per session without it)."""
    cache = getattr(request.config, "cache", None)
    where = (Path(cache.mkdir("fleet-robot-side")) if cache is not None
             else tmp_path_factory.mktemp("fleet-robot-side"))
    return robot_env.robot_python(where)


@pytest.fixture
def fleets() -> Any:
    started: list[FleetRun] = []
    yield started
    for f in started:
        if f.proc.poll() is None:
            f.proc.kill()
            f.proc.wait()


def _config(tmp: Path, ports: list[int], duration: float, extra: str = "") -> Path:
    """configs/turtlebots.toml on the fleet's router(s), for ``duration`` s."""
    text = (CONFIGS / "turtlebots.toml").read_text()
    connect = ", ".join(f'"tcp/127.0.0.1:{p}"' for p in ports)
    text = re.sub(r"(?m)^connect = .*$", f"connect = [{connect}]", text)
    text = re.sub(r"(?m)^duration = .*$", f"duration = {duration}", text)
    for line in extra.splitlines():  # [ros2] keys replaced in place
        key = line.split("=")[0].strip()
        text, n = re.subn(rf"(?m)^{key} = .*$", line, text)
        if n == 0:
            text += line + "\n"
    path = tmp / "tb.toml"
    path.write_text(text)
    load_config(path)
    return path


def _fleet_and_config(tmp: Path, fleets: list[FleetRun], python: Path, duration: float,
                      extra: str = "", routers: int = 1,
                      fleet_args: tuple[str, ...] = ()) -> tuple[FleetRun, Path]:
    path = _config(tmp, [free_port() for _ in range(routers)], duration, extra)
    fleet = FleetRun(path, tmp, python, *fleet_args)
    fleets.append(fleet)
    return fleet, path


def _live_run(tmp: Path, fleets: list[FleetRun], up_runs: list[UpRun], python: Path,
              tick: int) -> tuple[FleetRun, UpRun]:
    """A 60 s run on a fleet of its own, nothing recorded, past its given tick."""
    fleet, cfg_path = _fleet_and_config(tmp, fleets, python, duration=60.0)
    run = UpRun(cfg_path, tmp / "run", "--no-record")
    up_runs.append(run)
    run.wait_for(r"^all \d+ roles live")
    run.wait_tick(tick)
    return fleet, run


def _wire_clean(rep: dict[str, Any]) -> None:
    """Every command a robot got carried rmw_zenoh's attachment with a GID of a publisher in
    its graph, in sequence, on the key of its type and hash."""
    for robot, r in rep["robots"].items():
        assert r["checks"] == {"dropped_bad_attachment": 0, "unknown_gid": 0,
                               "sequence_not_increasing": 0, "other_type_or_hash": 0}, robot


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


def _formation(run: UpRun, fleet: FleetRun, cfg_path: Path) -> dict[str, Any]:
    """The run ends well: every final bonded distance within r_d ± band, every robot's last
    command zero, each robot driven and its wire clean; the fleet's report."""
    assert run.finish() == 0, run.output
    rep = fleet.finish()
    print("\n".join(fleet.lines[-5:]))
    p = load_config(cfg_path).potential
    assert rep["min_distance"] > p.c
    for pair, d in rep["final_distances"].items():
        assert abs(d - p.r_d) <= p.band_halfwidth, (pair, d)
    for robot, r in rep["robots"].items():
        assert r["last_command"] == [0.0, 0.0], robot
        assert _moving(r["commands"], 0.0), robot
    _wire_clean(rep)
    return rep


@pytest.mark.parametrize(("routers", "fleet_args"), [(1, ()), (3, ()), (1, ("--linked",))],
                         ids=["central router", "a router per robot",
                              "robots' routers linked to a central one"])
def test_swarm_up_drives_the_fleet_into_formation(routers: int, fleet_args: tuple[str, ...],
                                                  tmp_path: Path, fleets: list[FleetRun],
                                                  up_runs: list[UpRun], robot_python: Path):
    """configs/turtlebots.toml as shipped (cmd_type auto) against Jazzy TurtleBots on Zenoh
    1.6.2: their nodes on one central router, on three routers not linked to each other, and
    on routers of their own linked to a central one."""
    fleet, cfg_path = _fleet_and_config(tmp_path, fleets, robot_python, duration=20.0,
                                        routers=routers, fleet_args=fleet_args)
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
    assert "RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64" in (
        listing.stdout)  # TwistStamped: what Jazzy's turtlebot3_node subscribes
    _formation(run, fleet, cfg_path)
    s = summarize(Trajectory.load(run.out / "trajectory.npz"))
    assert s.settle_time is not None and s.min_distance > s.c, run.output
    # Driven the whole run but the ticks a late pose held it (a loaded machine's stalls).
    driven = next(ln for ln in run.lines if ln.startswith("driven: "))
    seconds = [float(x) for x in re.findall(r"robot \d (\S+) s", driven)]
    assert len(seconds) == 3 and all(18.0 <= x <= 20.0 for x in seconds), driven
    info = subprocess.run([sys.executable, "-m", "launcher.cli", "log", "info",
                           str(run.out / "log.mcap")], capture_output=True, text=True, cwd=ROOT)
    assert info.returncode == 0, info.stderr
    assert "/events/plant" in info.stdout and "summary:" in info.stdout
    logged = re.search(r"robot 3: driven (\d+\.\d\d) s of 20 s", info.stdout)
    assert logged and float(logged.group(1)) == seconds[2], info.stdout  # the same figure
    assert "geometry_msgs/msg/TwistStamped, chosen by cmd_type auto" in info.stdout, info.stdout


def test_pose_jump_pose_loss_and_agent_kill_each_stop_their_robot(
        tmp_path: Path, fleets: list[FleetRun], up_runs: list[UpRun], robot_python: Path):
    fleet, run = _live_run(tmp_path, fleets, up_runs, robot_python, 40)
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
                                  up_runs: list[UpRun], robot_python: Path):
    """SIGKILL of `swarm up`: the world's death signal (SIGTERM) lets it send the zeros.
    SIGKILL of the world itself: its guard sees its pipe close and sends them."""
    fleet, run = _live_run(tmp_path, fleets, up_runs, robot_python, 40)
    world = psutil.Process(_pid_of(run.proc.pid, "simworld"))
    guard = psutil.Process(_pid_of(world.pid, "bus.ros2.guard"))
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


def _up_refused(cfg_path: Path, tmp: Path) -> tuple[subprocess.CompletedProcess[str], list[str]]:
    """`swarm up` that must stop before the start; its result and the world's error lines."""
    done = subprocess.run([sys.executable, "-m", "launcher.cli", "up", str(cfg_path), "--out",
                           str(tmp / "run"), "--no-progress"], capture_output=True,
                          text=True, cwd=ROOT, timeout=180)
    assert done.returncode != 0, done.stdout + done.stderr
    world_log = (tmp / "run" / "roles" / "world.log").read_text()
    return done, [ln for ln in world_log.splitlines() if ln.startswith("error:")]


def test_a_robot_without_pose_keeps_the_run_from_starting(tmp_path: Path,
                                                          fleets: list[FleetRun],
                                                          robot_python: Path):
    fleet, cfg_path = _fleet_and_config(tmp_path, fleets, robot_python, duration=10.0,
                                        extra="pose_timeout = 2.0")
    text = cfg_path.read_text().replace(
        "[[leaders]]", "[[robots]]\nid = 4\nstart = [300.0, 0.0, 0.0]\n\n[[leaders]]", 1)
    cfg_path.write_text(text)
    done, lines = _up_refused(cfg_path, tmp_path)
    assert lines == ["error: world: robot 4: /robot4/cmd_vel has no subscriber; /robot4/odom "
                     "has no publisher (no node in /robot4; nodes seen: "
                     "/robot1/turtlebot3_node, /robot2/turtlebot3_node, "
                     "/robot3/turtlebot3_node)"]
    assert "error: world (pid" in done.stderr and f"  {lines[0]}" in done.stderr, done.stderr
    rep = fleet.finish()
    assert all(not r["commands"] for r in rep["robots"].values())  # nothing was sent


def test_twist_to_jazzy_turtlebots_stops_before_anything_moves(tmp_path: Path,
                                                               fleets: list[FleetRun],
                                                               robot_python: Path):
    """The issue's day-one failure: a config sending Twist to TwistStamped subscribers."""
    fleet, cfg_path = _fleet_and_config(
        tmp_path, fleets, robot_python, duration=10.0,
        extra='cmd_type = "geometry_msgs/msg/Twist"\npose_timeout = 5.0', fleet_args=(
            "--unstamped", "3"))  # robot 3 as Humble's burger.yaml: Twist, so it is ready
    done, lines = _up_refused(cfg_path, tmp_path)
    assert lines == [
        f"error: world: robot {i}: /robot{i}/cmd_vel is subscribed as "
        f"geometry_msgs/msg/TwistStamped by /robot{i}/turtlebot3_node; the config sends "
        f"geometry_msgs/msg/Twist — set [ros2] cmd_type (nodes seen: /robot{i}/turtlebot3_node)"
        for i in (1, 2)]
    assert done.stderr.rstrip().splitlines()[-1].startswith("error: world (pid"), done.stderr
    rep = fleet.finish()
    assert all(not r["commands"] for r in rep["robots"].values())  # nothing was sent


def test_a_node_that_dies_is_lost_and_one_that_comes_back_is_an_event(
        tmp_path: Path, fleets: list[FleetRun], up_runs: list[UpRun], robot_python: Path):
    """Robot 1's node dies and comes back (its odometry from zero: stopped for good); robot
    2's dies for good: the run that ends without it exits non-zero, naming it last."""
    fleet, cfg_path = _fleet_and_config(tmp_path, fleets, robot_python, duration=12.0,
                                        routers=3)
    run = UpRun(cfg_path, tmp_path / "run", "--no-record")
    up_runs.append(run)
    run.wait_for(r"^all \d+ roles live")
    run.wait_tick(40)
    t_die = fleet.send("die 1")
    fleet.send("revive 1")
    fleet.send("die 2")
    code = run.finish()
    rep = fleet.finish()
    assert code == 1, run.output
    assert run.lines[-1].startswith("error: world (pid") and run.lines[-1].endswith(
        "robot 2: /robot2/cmd_vel has no subscriber of geometry_msgs/msg/TwistStamped; "
        "/robot2/odom has no publisher since t = " + run.lines[-1].split("since t = ")[1]), (
        run.output)
    assert "then lost" in run.lines[-1]
    driven = next(ln for ln in run.lines if ln.startswith("driven: "))
    assert "robot 3 12.00 s" in driven and "robot 2 " in driven, driven
    one = rep["robots"]["1"]["commands"]
    assert not _moving([c for c in one if c[0] > t_die], t_die)  # never driven again
    assert rep["robots"]["3"]["last_command"] == [0.0, 0.0]
    _wire_clean(rep)


def test_nothing_crosses_between_the_robots_router_and_the_run(
        tmp_path: Path, fleets: list[FleetRun], up_runs: list[UpRun], robot_python: Path):
    fleet, run = _live_run(tmp_path, fleets, up_runs, robot_python, 20)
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


@pytest.mark.parametrize("fleet_args", [(), ("--linked",)],
                         ids=["a router per robot", "a router per robot, linked to each other"])
def test_swarm_ros2_graph_is_the_preflight_check(fleet_args: tuple[str, ...], tmp_path: Path,
                                                 fleets: list[FleetRun], robot_python: Path):
    """`swarm ros2 graph` on a router per robot: every robot ready (exit 0), its odometry at
    its 20 Hz (linked routers deliver each pose on every session: counted once); a config
    with a fourth robot nobody plays: not ready (exit 1), named."""
    fleet, cfg_path = _fleet_and_config(tmp_path, fleets, robot_python, duration=10.0,
                                        routers=3, fleet_args=fleet_args)

    def graph(path: Path) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "launcher.cli", "ros2", "graph", str(path),
                               "--wait", "2"], capture_output=True, text=True, cwd=ROOT,
                              timeout=120)

    ok = graph(cfg_path)
    print(ok.stdout)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    out = ok.stdout.splitlines()
    assert out[0].endswith("2 s: 3 nodes") and "  /robot2/turtlebot3_node" in out
    assert ("  /robot1/cmd_vel [geometry_msgs/msg/TwistStamped] "
            "RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64") in out
    assert "    subscriber /robot1/turtlebot3_node (reliability default, durability default, " \
           "keep_last 10)" in out
    for i in (1, 2, 3):
        line = next(ln for ln in out if ln.startswith(f"  robot {i}: "))
        rate = float(re.search(r"odom (\S+) Hz", line).group(1))  # type: ignore[union-attr]
        assert line.startswith(f"  robot {i}: ready; pose /robot{i}/odom ") and 10 <= rate <= 22
        assert line.endswith(f"cmd /robot{i}/cmd_vel subscribed as "
                             f"geometry_msgs/msg/TwistStamped by /robot{i}/turtlebot3_node")
    assert out[-1] == "every robot ready"
    four = tmp_path / "four.toml"
    four.write_text(cfg_path.read_text().replace(
        "[[leaders]]", "[[robots]]\nid = 4\nstart = [300.0, 0.0, 0.0]\n\n[[leaders]]", 1)
        .replace(f'"{fleet.endpoints[2]}"]', f'"{fleet.endpoints[2]}", "{fleet.endpoints[0]}"]'))
    bad = graph(four)
    assert bad.returncode == 1, bad.stdout + bad.stderr
    assert any(ln.startswith("  robot 4: NOT READY: /robot4/cmd_vel has no subscriber; "
                             "/robot4/odom has no publisher") for ln in bad.stdout.splitlines())
    fleet.finish()


def test_a_lab_that_requires_the_safety_filter_drives_the_fleet_through_it(
        tmp_path: Path, fleets: list[FleetRun], up_runs: list[UpRun], robot_python: Path):
    """``[ros2] require_safety`` with ``[safety]`` (docs/safety.md): the run starts, every
    command the TurtleBots are sent went through the filter (logged with its nominal (u, ω)),
    and the fleet still forms."""
    fleet, cfg_path = _fleet_and_config(tmp_path, fleets, robot_python, duration=20.0,
                                        extra="require_safety = true\n[safety]\nradius = 35.0")
    cfg = load_config(cfg_path)
    assert cfg.ros2.require_safety and cfg.safety is not None
    run = UpRun(cfg_path, tmp_path / "run")
    up_runs.append(run)
    rep = _formation(run, fleet, cfg_path)
    assert rep["min_distance"] >= 35.0
    cmds = [msgspec.json.decode(m.data, type=WheelCommand)
            for m in read_log(run.out / "log.mcap").messages if m.topic.endswith("/cmd")]
    assert len(cmds) > 100
    assert all(c.intervened or (c.u, c.omega) == (c.nominal_u, c.nominal_omega) for c in cmds)
    assert any(c.nominal_u != 0.0 for c in cmds)  # a filtered command carries its nominal
    assert re.search(r"^safety filter: \d+ commands changed", run.output, re.M), run.output


def test_a_second_swarm_up_of_a_fleet_already_driven_is_refused(
        tmp_path: Path, fleets: list[FleetRun], up_runs: list[UpRun], robot_python: Path):
    """One driver per robot: while a run drives the fleet, a second `swarm up` of the same
    config stops before its start, one line per robot naming the first run's nodes (its bridge
    and its guard: the same names as its own, other sessions); the first runs on to its end."""
    fleet, cfg_path = _fleet_and_config(tmp_path, fleets, robot_python, duration=20.0)
    first = UpRun(cfg_path, tmp_path / "first", "--no-record")
    up_runs.append(first)
    first.wait_for(r"^all \d+ roles live")
    first.wait_tick(20)
    graph = subprocess.run([sys.executable, "-m", "launcher.cli", "ros2", "graph",
                            str(cfg_path), "--wait", "1"], capture_output=True, text=True,
                           cwd=ROOT, timeout=120)  # the lab's pre-flight check says so too
    assert graph.returncode == 1, graph.stdout + graph.stderr
    said = graph.stdout.splitlines()
    assert all(any(ln.startswith(f"  robot {i}: TAKEN: /robot{i}/cmd_vel is already published "
                                 "on by /swarm_bridge (session ") for ln in said)
               for i in (1, 2, 3)), graph.stdout
    t0 = time.monotonic()
    done, lines = _up_refused(cfg_path, tmp_path)
    print(f"the second swarm up refused after {time.monotonic() - t0:.1f} s")
    assert len(lines) == 3, done.stdout + done.stderr
    for i, line in zip((1, 2, 3), lines, strict=True):
        assert re.fullmatch(
            rf"error: world: robot {i}: /robot{i}/cmd_vel is already published on by "
            r"/swarm_bridge \(session \w+\), /swarm_bridge_guard \(session \w+\): another run "
            r"or a teleop drives it; stop it, or set \[ros2\] shared = true if sharing the "
            r"robots is intended", line), line
        assert f"  {line}" in done.stderr, done.stderr
    assert first.finish() == 0, first.output
    rep = fleet.finish()
    for r in rep["robots"].values():
        assert r["last_command"] == [0.0, 0.0] and _moving(r["commands"], 0.0)
    _wire_clean(rep)  # every command the robots got was the first run's


def _teleop(fleet: FleetRun, robot: int, count: int) -> tuple[float, float]:
    """A teleop (tests/fleet/teleop.py) sending ``count`` commands of 0.05 m/s at 10 Hz to
    robot ``robot``, to its end; when it began (its publisher declared) and ended
    (CLOCK_MONOTONIC)."""
    teleop = subprocess.run(
        [sys.executable, "-m", "tests.fleet.teleop", "--router", f"127.0.0.1:{fleet.port}",
         "--topic", f"/robot{robot}/cmd_vel", "--count", str(count), "--rate", "10",
         "--speed", "0.05"], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert teleop.returncode == 0, teleop.stdout + teleop.stderr
    on, off = (re.search(rf"teleop: {w} at (\S+)", teleop.stdout) for w in ("publishing", "done"))
    assert on is not None and off is not None, teleop.stdout
    return float(on.group(1)), float(off.group(1))


def test_a_teleop_mid_run_is_named_takes_its_robot_over_and_hands_it_back(
        tmp_path: Path, fleets: list[FleetRun], up_runs: list[UpRun], robot_python: Path):
    """A person's teleop (ROBOTIS's zenoh-ros2-sdk, an rmw_zenoh we did not write) sends 40
    commands to robot 1 mid-run: the run names it in an event, sends robot 1 nothing while
    it publishes (robot 1 gets only the teleop's commands), drives it again once it has gone,
    and the summary and `swarm log info` say who drove it when."""
    fleet, cfg_path = _fleet_and_config(tmp_path, fleets, robot_python, duration=20.0)
    run = UpRun(cfg_path, tmp_path / "run")
    up_runs.append(run)
    run.wait_for(r"^all \d+ roles live")
    run.wait_tick(40)
    t_on, t_off = _teleop(fleet, 1, 40)
    assert run.finish() == 0, run.output
    rep = fleet.finish()
    one = rep["robots"]["1"]["commands"]
    grace = 1.0  # the token's way to the bridge and its next tick, on a loaded machine
    swarm = [t for t, v, w in one if (v, w) != (0.05, 0.0)]
    print(f"last swarm command {max(t for t in swarm if t <= t_off) - t_on:.3f} s after the "
          f"teleop's token, first again {min(t for t in swarm if t > t_off) - t_off:.3f} s "
          "after it went")
    held = [(v, w) for t, v, w in one if t_on + grace <= t <= t_off]
    assert len(held) >= 20 and set(held) == {(0.05, 0.0)}, held  # the teleop's, only
    assert _moving([c for c in one if c[0] > t_off + grace and (c[1], c[2]) != (0.05, 0.0)],
                   t_off)  # the swarm's again
    assert rep["robots"]["1"]["last_command"] == [0.0, 0.0]
    for i in ("2", "3"):  # driven throughout, by the swarm alone
        assert _moving([c for c in rep["robots"][i]["commands"] if t_on + grace <= c[0] <= t_off],
                       t_on)
    came = r"/teleop_twist_keyboard \(session \w+\)"
    driven = next(ln for ln in run.lines if ln.startswith("driven: "))
    assert re.search(rf"robot 1 \S+ s \(also driven by {came} from t = \S+ s to \S+ s\)",
                     driven), driven
    assert "foreign_driver 2" in next(ln for ln in run.lines if ln.startswith("events: "))
    info = subprocess.run([sys.executable, "-m", "launcher.cli", "log", "info",
                           str(run.out / "log.mcap")], capture_output=True, text=True, cwd=ROOT)
    assert info.returncode == 0, info.stderr
    assert re.search(rf"t = \S+ s robot 1: {came} publishes on /robot1/cmd_vel: the swarm "
                     "sends it nothing until it goes", info.stdout), info.stdout
    assert re.search(rf"t = \S+ s robot 1: {came} no longer publishes on /robot1/cmd_vel "
                     r"\(since t = \S+ s\); handed back to the swarm", info.stdout), info.stdout


def test_on_foreign_stop_ends_the_run_when_a_teleop_appears(
        tmp_path: Path, fleets: list[FleetRun], up_runs: list[UpRun], robot_python: Path):
    """``on_foreign = "stop"``: a teleop appearing on robot 2's cmd_vel stops the run (every
    robot sent zero velocity), which exits non-zero naming the robot and the node."""
    fleet, cfg_path = _fleet_and_config(tmp_path, fleets, robot_python, duration=30.0,
                                        extra='on_foreign = "stop"')
    run = UpRun(cfg_path, tmp_path / "run", "--no-record")
    up_runs.append(run)
    run.wait_for(r"^all \d+ roles live")
    run.wait_tick(40)
    t_on, _ = _teleop(fleet, 2, 10)
    assert run.finish() != 0, run.output
    driven = next(ln for ln in run.lines if ln.startswith("driven: "))
    assert re.search(r"robot 2 \S+ s \(also driven by /teleop_twist_keyboard \(session \w+\) "
                     r"from t = \S+ s\)", driven), driven
    assert re.search(r"error: world: the run stopped: robot 2: /robot2/cmd_vel is published "
                     r"on by /teleop_twist_keyboard \(session \w+\) \(on_foreign = \"stop\"\)",
                     run.output), run.output
    rep = fleet.finish()
    for i in ("1", "3"):
        assert rep["robots"][i]["last_command"] == [0.0, 0.0], i
    two = rep["robots"]["2"]["commands"]
    assert any(v == w == 0.0 for t, v, w in two if t >= t_on), "robot 2 never stopped"
