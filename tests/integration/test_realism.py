"""`swarm up` with [realism]: each term's statistics measured from the run's log match the
config within sampling error, and a lockstep run still equals `swarm sim` bit for bit."""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import msgspec
import numpy as np

from runlog.logfile import read_log
from runlog.readback import logged_messages
from runlog.realism import sensed_errors
from swarm.config.model import Config, load_config
from swarm.law.wheels import unicycle_to_wheels
from swarm.sim.run import simulate
from swarm.sim.trajectory import Trajectory
from swarm.wire.messages import Message, Pose, TruePose, WheelCommand

from ..conftest import CONFIGS
from .conftest import UpRun, variant

SENSING = """
[realism]
pose_sigma = 2.0
heading_sigma = 0.05
pose_rate = 30.0
pose_latency = 0.05
outlier_rate = 0.05
outlier_sigma = 30.0
slip = 0.2
"""


def _run(tmp_path: Path, up_runs: list[UpRun], tables: str, **run: object
         ) -> tuple[Config, list[Message], Trajectory]:
    cfg_path = variant(CONFIGS / "two_leaders.toml", tmp_path / "real.toml", run=run,
                       tables=tables)
    up = UpRun(cfg_path, tmp_path / "run")
    up_runs.append(up)
    assert up.finish() == 0, up.output
    log = read_log(up.out / "log.mcap")
    return load_config(cfg_path), list(logged_messages(log)), Trajectory.load(
        up.out / "trajectory.npz")


def _by(msgs: list[Message], kind: type[Message]) -> dict[tuple[int, int], Message]:
    return {(m.id, m.tick): m for m in msgs if isinstance(m, kind)}  # type: ignore[attr-defined]


def _assert_equals_sim(cfg: Config, traj: Trajectory) -> None:
    ref = simulate(cfg)
    for name in ("poses", "sensed", "u", "omega", "leaders"):
        np.testing.assert_array_equal(getattr(traj, name), getattr(ref, name), err_msg=name)


def test_sensing_and_slip_statistics_from_the_log(tmp_path: Path, up_runs: list[UpRun]):
    cfg, msgs, traj = _run(tmp_path, up_runs, SENSING, duration=10.0)
    r, dt = cfg.realism, cfg.run.dt
    truth = _by(msgs, TruePose)
    assert len(truth) == 3 * (cfg.steps + 1)

    sensed = sensed_errors(msgs)
    assert sensed is not None
    e = sensed.errors  # each frame once: the reading - the truth of the tick it shows
    frames = len(e) / 3
    assert abs(frames - r.pose_rate * (cfg.run.duration - r.pose_latency)) <= 2, frames
    # Once the first frame has arrived, a reading is at least the latency old and at most
    # one frame and one tick more.
    ages = sensed.ages[sensed.ticks * dt >= r.pose_latency + 1 / r.pose_rate] * dt
    assert ages.min() >= r.pose_latency - 1e-9
    assert ages.max() <= r.pose_latency + 1 / r.pose_rate + dt + 1e-9

    # Inliers: σ within 4 standard errors (sd of a sample sd: σ / sqrt(2n)).
    assert r.pose_sigma is not None
    inlier = (np.abs(e[:, :2]) < 5 * r.pose_sigma).all(axis=1)
    xy = e[inlier, :2].ravel()
    assert abs(xy.std() - r.pose_sigma) < 4 * r.pose_sigma / math.sqrt(2 * xy.size)
    assert abs(e[:, 2].std() - r.heading_sigma) < 4 * r.heading_sigma / math.sqrt(2 * len(e))
    # Outliers: a frame's error beyond 5σ on an axis: rate × P(|N(0, 30)| > 10 on x or y).
    p_in = math.erf(5 * r.pose_sigma / r.outlier_sigma / math.sqrt(2))
    p = r.outlier_rate * (1 - p_in**2)
    n_out = int((~inlier).sum())
    assert abs(n_out - p * len(e)) < 4 * math.sqrt(len(e) * p * (1 - p)) + 1, n_out

    # Slip: the wheels' ground speeds (the logged u, ω of the tick after, through the inverse
    # of eq. (2)) against the saturated commands: a fraction uniform on [0, slip] lost.
    cmds, m = _by(msgs, WheelCommand), cfg.robot
    lost = []
    for (i, k), c in cmds.items():
        after = truth.get((i, k + 1))
        if after is None:
            continue
        ground = unicycle_to_wheels(after.u, after.omega,  # type: ignore[attr-defined]
                                    m.wheel_radius, m.axle_length)
        for w, g in zip((c.w_left, c.w_right), ground, strict=True):  # type: ignore[attr-defined]
            w = min(max(w, -m.max_wheel_speed), m.max_wheel_speed)
            if abs(w) > 1.0:
                lost.append(1 - g / w)
    s = np.array(lost)
    assert s.min() > -1e-9 and s.max() < r.slip + 1e-9
    assert abs(s.mean() - r.slip / 2) < 4 * r.slip / math.sqrt(12 * s.size), s.mean()

    _assert_equals_sim(cfg, traj)
    assert traj.sensed is not None and not np.array_equal(traj.sensed, traj.poses)


def test_wheel_lag_time_constant_from_the_log(tmp_path: Path, up_runs: list[UpRun]):
    cfg, msgs, traj = _run(tmp_path, up_runs, "[realism]\nwheel_lag = 0.1\n", duration=3.0)
    m, dt = cfg.robot, cfg.run.dt
    cmds, truth = _by(msgs, WheelCommand), _by(msgs, TruePose)
    # Per robot and wheel: the saturated commands c_k and the ground speeds g_k the log says
    # moved the robot; fit τ of τ ẇ = c - w (w from rest) to them by least squares.
    series = defaultdict(list)
    for (i, k), c in sorted(cmds.items()):
        after = truth.get((i, k + 1))
        if after is None:
            continue
        g = unicycle_to_wheels(after.u, after.omega,  # type: ignore[attr-defined]
                               m.wheel_radius, m.axle_length)
        for side, (w, gw) in enumerate(zip((c.w_left, c.w_right), g,  # type: ignore[attr-defined]
                                           strict=True)):
            series[(i, side)].append((min(max(w, -m.max_wheel_speed), m.max_wheel_speed), gw))

    def misfit(tau: float) -> float:
        keep, mean = math.exp(-dt / tau), tau / dt * -math.expm1(-dt / tau)
        err = 0.0
        for pairs in series.values():
            w = 0.0
            for c, g in pairs:
                err += (c + (w - c) * mean - g) ** 2
                w = c + (w - c) * keep
        return err

    taus = np.linspace(0.05, 0.2, 151)
    fitted = float(taus[int(np.argmin([misfit(t) for t in taus]))])
    assert abs(fitted - 0.1) < 0.0015, fitted
    assert misfit(0.1) < 1e-18 * len(series) * cfg.steps  # the model, to rounding
    _assert_equals_sim(cfg, traj)


def test_network_loss_rate_from_a_realtime_log(tmp_path: Path, up_runs: list[UpRun]):
    cfg, msgs, _ = _run(tmp_path, up_runs, "[realism]\nloss = { pose = 0.2 }\n",
                        duration=6.0, mode="realtime")
    # An agent publishes its pose, then its command, every control period: the commands
    # count what was sent, the recorded poses what arrived.
    sent = sum(isinstance(m, WheelCommand) for m in msgs)
    heard = sum(isinstance(m, Pose) for m in msgs)
    rate = 1 - heard / sent
    assert abs(rate - 0.2) < 4 * math.sqrt(0.2 * 0.8 / sent), (heard, sent)
    assert not any(isinstance(m, TruePose) for m in msgs)  # no plant term: nothing to log
    assert cfg.realism.network and not cfg.realism.plant


def test_network_delay_from_a_realtime_log(tmp_path: Path, up_runs: list[UpRun]):
    """``delay_ms`` of the commands, measured as the recorder times them (each command's
    router stamp less its state's, ``/timing/commands``): never shorter than the delay (the
    agent holds each command that long before it leaves), and its median within one control
    period of it."""
    cfg, _, _ = _run(tmp_path, up_runs, "[realism]\ndelay_ms = { cmd = 8.0 }\n",
                     duration=4.0, mode="realtime")
    timed = [msgspec.json.decode(m.data) for m in read_log(tmp_path / "run" / "log.mcap").messages
             if m.topic == "/timing/commands"]
    latency = [tm["latency_ms"] for tm in timed if tm["latency_ms"] >= 0]
    assert len(latency) > 0.9 * len(timed) > 100
    period_ms = 1e3 / cfg.realtime.control_rate
    assert min(latency) >= 8.0
    assert float(np.median(latency)) < 8.0 + period_ms
