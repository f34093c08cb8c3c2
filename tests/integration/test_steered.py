"""`swarm up` in realtime with a leader steered from a ROS 2 teleop node: a router process and
a teleop process (zenoh-ros2-sdk) beside the run; the leader follows the Twist, every
reference is in the log, and `swarm replay --verify` recomputes every command."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from bus.session import free_port
from runlog.logfile import read_log
from tests.leader.standins import started

from .conftest import CONFIGS, ROOT, UpRun, variant

TOPIC = "/teleop/cmd_vel"


def test_a_steered_run_follows_the_teleop_and_verifies(tmp_path: Path,
                                                       up_runs: list[UpRun]) -> None:
    port = free_port()
    procs = [started([sys.executable, "-m", "tests.fleet.router", f"tcp/127.0.0.1:{port}"],
                      "router:")]
    try:
        procs.append(started([sys.executable, "-m", "tests.leader.teleop", str(port), TOPIC],
                              "teleop: up"))
        teleop = procs[-1]
        assert teleop.stdin is not None
        teleop.stdin.write("0.1 0.05\n")  # 10 cm/s, 0.05 rad/s
        teleop.stdin.flush()
        text = (CONFIGS / "one_leader.toml").read_text()
        old = text[text.index("u = 15.0"):text.index("follower = 1")]
        steered = tmp_path / "steer.toml"
        steered.write_text(text.replace(old, f'steer = {{ topic = "{TOPIC}" }}\n'))
        cfg_path = variant(steered, tmp_path / "steered.toml",
                           run={"mode": "realtime", "duration": 6.0},
                           tables=f'[ros2]\nconnect = ["tcp/127.0.0.1:{port}"]\n')
        run = UpRun(cfg_path, tmp_path / "run")
        up_runs.append(run)
        assert run.finish() == 0, run.output
        log = read_log(run.out / "log.mcap")
        refs = [m.json() for m in log.messages if m.topic == "leader/1/ref"]
        assert refs, "no reference in the log"
        assert {(r["u"], r["omega"]) for r in refs} <= {(0.0, 0.0), (10.0, 0.05)}
        moving = [r for r in refs if r["u"] == 10.0]
        assert len(moving) > len(refs) // 2, "the leader hardly followed the teleop"
        assert refs[-1]["y"] > 10.0  # driven along +y, its start heading
        verify = subprocess.run([sys.executable, "-m", "launcher.cli", "replay", "--verify",
                                 str(run.out / "log.mcap")], cwd=ROOT, capture_output=True,
                                text=True, timeout=300)
        assert verify.returncode == 0, verify.stdout + verify.stderr
        assert " commands of ticks " in verify.stdout and "match in every field" in verify.stdout
    finally:
        for proc in reversed(procs):
            if proc.poll() is None:
                proc.terminate()
                proc.wait(10)
