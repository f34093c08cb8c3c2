"""The stand-in fleet (see the package docstring): each robot's computer as processes.

A config's ``[ros2] connect`` says where the robots' routers are, and the fleet plays it: one
endpoint per robot is a router per robot (each robot's ``rmw_zenohd``, not linked to the
others), one endpoint is a central router every robot's nodes connect to (what
``ZENOH_CONFIG_OVERRIDE='connect/endpoints=["tcp/HOST:7447"]'`` does on a real robot; with
``--linked`` each robot keeps a router of its own, linked to the central one — or, one
endpoint per robot, each robot's router linked to the first robot's). Routers
and robots run on ``--python`` (the robots' side's Zenoh: its own environment with
eclipse-zenoh 1.6.2, :mod:`tests.fleet.robot_env`); this process only starts them, relays
lines to them, and gathers their reports.
"""

from __future__ import annotations

import argparse
import cmath
import itertools
import json
import math
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

from bus.session import free_port
from swarm.config.model import Config, load_config
from swarm.config.ros2 import PlantKind, PoseSource

ROOT = Path(__file__).resolve().parents[2]
READY_TIMEOUT = 120.0
"""Seconds for a router or a robot to say it is up (a cold Python importing rosbags on a
loaded machine takes several)."""


_SAY = threading.Lock()


def say(text: str) -> None:
    """One whole line on stdout (the children's lines are relayed from other threads)."""
    with _SAY:
        sys.stdout.write(text + "\n")
        sys.stdout.flush()


def lab_starts(cfg: Config) -> dict[int, tuple[float, float, float]]:
    """Where each robot stands in the lab (m, yaw from +x): its config start mapped by
    ``[ros2]`` (``origin`` for a shared frame; each robot's own start for ``"start"``)."""
    r = cfg.ros2
    m = r.metres_per_unit
    x0, y0, phi0 = (0.0, 0.0, 0.0) if r.pose_frame == "start" else r.origin
    out = {}
    real = cfg.robot_ids_on(PlantKind.ROS2)  # a config's virtual robots are the world's
    for rc in (rc for rc in cfg.robots if rc.id in real):
        x, y, th = rc.start
        p = complex(x0, y0) + m * cmath.exp(1j * phi0) * complex(x, y)
        out[rc.id] = (p.real, p.imag, th + math.pi / 2 + phi0)
    return out


class _Proc:
    """A child with its lines pumped to our stdout (prefixed) and waited on."""

    def __init__(self, argv: list[str], ready: str, stdin: bool = False) -> None:
        self.proc = subprocess.Popen(argv, cwd=ROOT, text=True, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT,
                                     stdin=subprocess.PIPE if stdin else subprocess.DEVNULL)
        self.ready = threading.Event()
        self._pattern = ready
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            if line.startswith(self._pattern):
                self.ready.set()
            say(f"fleet: {line.rstrip()}")

    def wait_ready(self, what: str) -> None:
        """Until it says it is up; SystemExit if it ends first or takes too long."""
        until = time.monotonic() + READY_TIMEOUT
        while not self.ready.wait(0.2):
            if self.proc.poll() is not None or time.monotonic() > until:
                raise SystemExit(f"fleet: {what} did not start")

    def send(self, line: str) -> None:
        stdin: IO[str] | None = self.proc.stdin
        assert stdin is not None
        stdin.write(line + "\n")
        stdin.flush()

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def _distances(reports: dict[int, dict[str, Any]], m: float) -> tuple[dict[str, float], float]:
    final, least = {}, math.inf
    for a, b in itertools.combinations(sorted(reports), 2):
        pa, pb = reports[a]["lab_pose"], reports[b]["lab_pose"]
        final[f"{a}-{b}"] = math.dist(pa[:2], pb[:2]) / m
        ta, tb = reports[a]["trace"], reports[b]["trace"]
        for (_, xa, ya), (_, xb, yb) in zip(ta, tb, strict=False):  # both 10 Hz from boot
            least = min(least, math.dist((xa, ya), (xb, yb)) / m)
    return final, least


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tests.fleet", description=__doc__)
    p.add_argument("config", help="a config with [plant] kind = \"ros2\"")
    p.add_argument("--python", default=sys.executable,
                   help="the interpreter of the robots' side (default: this one)")
    p.add_argument("--unstamped", type=lambda s: {int(x) for x in s.split(",")}, default=set(),
                   metavar="IDS", help="robots whose cmd_vel is Twist (Humble's burger.yaml)")
    p.add_argument("--linked", action="store_true",
                   help="with one endpoint: each robot keeps a router of its own, linked to "
                        "that central one (ZENOH_CONFIG_OVERRIDE on the robot's rmw_zenohd); "
                        "with one per robot: each robot's router linked to the first's")
    p.add_argument("--lag", type=float, default=0.1, help="motor time constant (s)")
    p.add_argument("--report", type=Path, help="write the commands and distances here (JSON)")
    args = p.parse_args(argv)
    cfg = load_config(args.config)
    r = cfg.ros2
    ids = cfg.robot_ids_on(PlantKind.ROS2)
    if len(r.connect) not in (1, len(ids)):
        raise SystemExit(f"fleet: [ros2] connect lists {len(r.connect)} endpoints: one (a "
                         f"central router) or one per robot ({len(ids)})")
    per_robot = len(r.connect) == len(ids) > 1
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    routers: list[_Proc] = []
    robots: dict[int, _Proc] = {}
    tmp = Path(tempfile.mkdtemp(prefix="fleet-"))
    try:
        for k, e in enumerate(r.connect):  # with --linked, a robot's router to the first's
            link = r.connect[:1] if args.linked and per_robot and k else []
            routers.append(_Proc([args.python, "-m", "tests.fleet.router", e, *link],
                                 "router:"))
            routers[-1].wait_ready(f"the router on {e}")
        own = ({i: f"tcp/127.0.0.1:{free_port()}" for i in ids} if args.linked and not per_robot
               else {})
        for i, e in own.items():  # each robot's rmw_zenohd, linked to the central one
            routers.append(_Proc([args.python, "-m", "tests.fleet.router", e, r.connect[0]],
                                 "router:"))
            routers[-1].wait_ready(f"robot {i}'s router on {e}")
        for k, (i, start) in enumerate(lab_starts(cfg).items()):
            argv = [args.python, "-m", "tests.fleet.turtlebot3", "--id", str(i),
                    "--namespace", r.namespace_of(i), "--domain", str(r.domain_id),
                    "--router", own.get(i, r.connect[k if per_robot else 0]),
                    "--lag", str(args.lag),
                    "--report", str(tmp / f"robot{i}.json"), "--start", *map(str, start)]
            if r.pose is PoseSource.POSE:
                argv += ["--mocap", r.pose_topic_of(i)]
            if i in args.unstamped:
                argv.append("--unstamped")
            robots[i] = _Proc(argv, f"robot {i}: turtlebot3_node up", stdin=True)
        for i, robot in robots.items():
            robot.wait_ready(f"robot {i}")
        threading.Thread(target=_relay, args=(robots,), daemon=True).start()
        layout = (("a router per robot" if per_robot else "one router") + " on "
                  + ", ".join(r.connect) + (", each robot's own linked to it" if own else "")
                  + (", linked to the first" if args.linked and per_robot else ""))
        say(f"fleet: {len(robots)} robots, {layout} (domain {r.domain_id})")
        stop.wait()
    finally:
        for proc in [*robots.values(), *routers]:
            proc.stop()
    reports = {i: json.loads((tmp / f"robot{i}.json").read_text()) for i in robots}
    final, least = _distances(reports, r.metres_per_unit)
    for rep in reports.values():  # where it ended, in the config's length unit
        x, y, _ = rep["lab_pose"]
        rep["pose"] = [x / r.metres_per_unit, y / r.metres_per_unit]
    for i, rep in reports.items():
        v, w = rep["last_command"]
        say(f"fleet: robot {i}: last command v = {v:g} m/s, ω = {w:g} rad/s "
            f"({len(rep['commands'])} received; {rep['checks']})")
    say("fleet: final distances " + ", ".join(f"{k} {d:.2f}" for k, d in final.items())
        + f" (min over the run {least:.2f}) {cfg.run.length_unit}")
    if args.report is not None:
        args.report.write_text(json.dumps({"robots": {str(i): rep for i, rep in reports.items()},
                                           "final_distances": final, "min_distance": least}))
    return 0


def _relay(robots: dict[int, _Proc]) -> None:
    """Lines ``VERB ID [ARGS]`` on stdin to robot ID as ``VERB [ARGS]``."""
    for line in sys.stdin:
        words = line.split()
        if len(words) >= 2 and words[1].isdigit() and int(words[1]) in robots:
            robots[int(words[1])].send(" ".join([words[0], *words[2:]]))
        elif words:
            say(f"fleet: {line.strip()}: not VERB ID [ARGS] of a robot")
