"""Attacks on a running `swarm up`, as an outsider and as a wrong insider: nothing changes.

Each run is checked against what it must be regardless: the single-process simulation of the
same config, whole length, bit for bit (to 1e-9), with a finished log.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest
import zenoh

from bus.session import SessionError, open_session, zenoh_config
from runlog.logfile import read_log
from runlog.readback import config_of, trajectory_of
from runlog.topics import trajectory_topic
from swarm.config.model import load_config
from swarm.sim.run import simulate
from swarm.sim.trajectory import Trajectory
from swarm.wire.codec import decode, encode
from swarm.wire.messages import Event, Pose, WheelCommand, WorldClock

from ..conftest import CONFIGS, ROOT, SWARM
from .conftest import UpRun, variant
from .test_failures import _events
from .test_lockstep import _roles_of

BLOCK = zenoh.CongestionControl.BLOCK


def _cmd(robot: int, tick: int, w: float) -> bytes:
    return encode(WheelCommand(id=robot, tick=tick, t=tick * 0.01, w_left=w, w_right=w, u=0.0,
                               omega=0.0, theta_d=0.0, neighbours=[]))


def _raw_cmd(robot: int, tick: str, w: str) -> bytes:
    """A command as JSON text, so that NaN, Infinity and 1e308 can be written literally."""
    return (f'{{"id":{robot},"tick":{tick},"t":3.0,"w_left":{w},"w_right":1.0,"u":0.0,'
            '"omega":0.0,"theta_d":0.0,"neighbours":[]}').encode()


def _assert_untouched(run: UpRun, cfg_path: Path) -> None:
    """The run is the simulation of its config, whole length, and its log is complete."""
    cfg = load_config(cfg_path)
    traj = Trajectory.load(run.out / "trajectory.npz")
    assert len(traj.t) == cfg.steps + 1
    assert not np.isnan(traj.poses).any()
    np.testing.assert_allclose(traj.poses, simulate(cfg).poses, rtol=0, atol=1e-9)
    log = read_log(run.out / "log.mcap", keep=trajectory_topic)
    assert log.finished and log.metadata["swarm.recording.end"]["stopped_by"] == "end of run"
    assert len(trajectory_of(log, config_of(log)).t) == cfg.steps + 1


def test_an_outsider_cannot_join_a_run(tmp_path: Path, up_runs: list[UpRun]):
    cfg_path = variant(CONFIGS / "two_leaders.toml", tmp_path / "o.toml", run={"duration": 5.0})
    run = UpRun(cfg_path, tmp_path / "run")
    up_runs.append(run)
    run.wait_for(r"^all \d+ roles live")
    with pytest.raises(SessionError):
        open_session(zenoh_config(mode="client", endpoint=run.endpoint))
    wrong = {"transport/auth/usrpwd/user": "agent-1", "transport/auth/usrpwd/password": "guess"}
    with pytest.raises(SessionError):
        open_session(zenoh_config(mode="client", endpoint=run.endpoint, overrides=wrong))
    assert run.finish() == 0, run.output
    assert not (run.out / "secrets").exists()  # the run's credentials die with it


def test_a_wrong_insider_changes_nothing(tmp_path: Path, up_runs: list[UpRun]):
    """Agent 2's credentials: robot 1's command (valid, NaN, huge), robot 3's pose, a final
    clock, garbage on its own command key; on its own pose key, far from every agent's
    cells (so only the recorder hears them), a pose that says robot 3 and one past the run's
    end. Denied by the router or refused by the receivers, the recorder included: the log
    keeps them only as diagnostics, and `swarm replay --verify` of it finds every command."""
    cfg_path = variant(CONFIGS / "two_leaders.toml", tmp_path / "w.toml", run={"duration": 20.0})
    run = UpRun(cfg_path, tmp_path / "run")
    up_runs.append(run)
    run.wait_for(r"^all \d+ roles live")
    run.wait_tick(200)
    k = run.keys
    far = k.pose((10_000, 10_000), 2)
    with run.session_as(("agent", 2)) as s:
        for tick in range(200, 260):
            s.put(k.cmd(1), _cmd(1, tick, 20.0), congestion_control=BLOCK)
            s.put(k.pose((0, 0), 3), encode(Pose(id=3, tick=tick, t=tick * 0.01, x=100.0,
                                                 y=100.0, theta=0.0)))
            s.put(far, encode(Pose(id=3, tick=tick, t=tick * 0.01, x=0.0, y=0.0, theta=0.0)))
        steps = load_config(cfg_path).steps
        s.put(far, encode(Pose(id=2, tick=steps + 1, t=9.0, x=0.0, y=0.0, theta=0.0)))
        s.put(k.clock, encode(WorldClock(tick=steps, t=9.0, live=[], final=True)))
        s.put(k.cmd(1), _raw_cmd(1, "300", "NaN"))
        for tick, w in (("300", "NaN"), ("300", "Infinity"), ("300", "1e308"), ("-5", "1.0")):
            s.put(k.cmd(2), _raw_cmd(2, tick, w))  # its own key: the world refuses each
    assert run.finish() == 0, run.output
    # The world refused each of the four, and said so in malformed events (a few, not one per
    # payload: one per key and reason a second, with the count).
    assert 1 <= _events(run.output)["malformed"] <= 4, run.output
    assert _refused_in_events(run.out / "log.mcap") == 4
    _assert_untouched(run, cfg_path)
    log = read_log(run.out / "log.mcap", keep="/diagnostics/malformed".__eq__)
    assert k.topic(far) not in log.counts
    assert sum(b.json()["key"] == "pose/10000/10000/2" for b in log.messages) == 61
    verify = subprocess.run([*SWARM, "replay", str(run.out / "log.mcap"), "--verify"],
                            capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert verify.returncode == 0 and "match in every field" in verify.stdout, verify.stdout


def _refused_in_events(log_path: Path) -> int:
    """How many refused payloads the logged ``malformed`` events count."""
    log = read_log(log_path, keep="/events/malformed".__eq__)
    total = 0
    for m in log.messages:
        detail = decode(Event, m.data, m.topic).detail
        many = re.match(r"(\d+) refused like this: ", detail)
        total += int(many.group(1)) if many else 1
    return total


def test_a_hung_agent_does_not_stall_lockstep_and_is_taken_back(
        tmp_path: Path, up_runs: list[UpRun]):
    cfg_path = variant(CONFIGS / "two_leaders.toml", tmp_path / "h.toml", run={"duration": 20.0},
                       tables="[lockstep]\ndeadline = 0.5\nmax_missed = 3\n")
    run = UpRun(cfg_path, tmp_path / "run", "--no-record")
    up_runs.append(run)
    run.wait_for(r"^all \d+ roles live")
    victim = _roles_of(run.proc.pid)["agent 3"][0]
    run.wait_tick(300)
    os.kill(victim, signal.SIGSTOP)
    try:
        run.wait_tick(600)  # the run goes on without it, at full speed
    finally:
        os.kill(victim, signal.SIGCONT)
    assert run.finish() == 0, run.output
    ev = _events(run.output)
    assert ev["unresponsive"] == 1 and ev["responsive"] == 1, run.output
    assert ev["missed_deadline"] >= 3
    traj = Trajectory.load(run.out / "trajectory.npz")
    assert len(traj.t) == load_config(cfg_path).steps + 1
    moving = np.any(traj.poses[1:, 2] != traj.poses[:-1, 2], axis=-1)
    still = np.nonzero(~moving)[0]
    assert still[0] >= 300 and still[-1] < len(moving) - 100  # stood still, then moved again
