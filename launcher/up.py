"""``swarm up``: one OS process per role, watched, stopped cleanly, summarised.

The launcher opens the run's Zenoh router (loopback, a free port, multicast scouting off),
starts the recorder, the leader, one agent per robot and the world — each in its own process
group — and waits until every one has declared its liveliness token. The world then runs the
configured duration. Stopping escalates SIGINT → SIGTERM → SIGKILL per process group with
timeouts, also when the launcher is interrupted; when it is killed outright, every role
gets SIGTERM from the kernel (``bus.role.die_with_parent``).
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import IO

import numpy as np
import zenoh
from tqdm import tqdm

from bus.session import free_port, open_session, zenoh_config
from recorder.logfile import LogError
from swarm.config import Config, Mode
from swarm.keys import Keys, new_run_id
from swarm.messages import Event, EventKind, LeaderRef, RobotState, WheelCommand, WorldClock
from swarm.metrics import format_summary, summarize
from swarm.trajectory import Trajectory

__all__ = ["LaunchError", "UpOptions", "up"]

# The router's admin space lets an observer see who subscribes to what (Zenoh's own view).
_ROUTER_ADMIN = {"adminspace/enabled": True, "adminspace/permissions/read": True}
_RECORDER_FINISH_TIMEOUT = 30.0
_STOP_STEPS = ((signal.SIGINT, 5.0), (signal.SIGTERM, 3.0), (signal.SIGKILL, 2.0))


@dataclass(frozen=True)
class UpOptions:
    config_path: Path
    out_dir: Path | None = None
    run_id: str | None = None
    zenoh_config_file: str | None = None
    progress: bool | None = None
    startup_timeout: float = 60.0
    record: bool = True


@dataclass
class _Child:
    name: str
    proc: subprocess.Popen[bytes]
    log: IO[bytes]
    reported: bool = False

    @property
    def label(self) -> str:
        return f"{self.name} (pid {self.proc.pid})"


def _describe_exit(code: int) -> str:
    if code < 0:
        return f"was killed by {signal.Signals(-code).name}"
    return f"exited with code {code}"


class _Observer:
    """The launcher's own subscriptions: progress, events, membership and — when no
    recorder runs — the trajectory (with a recorder, it is read back from the log)."""

    def __init__(self, cfg: Config, session: zenoh.Session, keys: Keys, collect: bool) -> None:
        self.cfg = cfg
        ids = cfg.robot_ids
        self.row = {rid: k for k, rid in enumerate(ids)}
        self.lvs = sorted(lv.id for lv in cfg.leaders)
        self.lrow = {lid: k for k, lid in enumerate(self.lvs)}
        k = cfg.steps + 1
        self.poses = np.full((k, len(ids), 3), np.nan)
        self.wheels = np.full((k, len(ids), 2), np.nan)
        self.leaders = np.full((k, len(self.lvs), 3), np.nan)
        self.tick = -1
        self.final = threading.Event()
        self.events: list[Event] = []
        self.alive: set[str] = set()
        self.lock = threading.Lock()
        s = session
        self._subs = [
            s.declare_subscriber(keys.clock, self._on_clock),
            s.declare_subscriber(f"{keys.root}/event/**", self._on_event),
            s.liveliness().declare_subscriber(f"{keys.root}/alive/**", self._on_alive,
                                              history=True),
        ]
        # Without a recorder, the launcher keeps the tick traffic itself: the callbacks only
        # keep the bytes (it is the router's process, on the hot path); decoded after the run.
        self.raw: list[tuple[str, bytes]] = []
        self.keys = keys
        if collect:
            self._subs += [s.declare_subscriber(k, self._keeper(k)) for k in
                           (keys.state("*"), keys.cmd("*"), keys.ref("*"))]

    def _keeper(self, kind: str) -> Callable[[zenoh.Sample], None]:
        def keep(sample: zenoh.Sample) -> None:
            self.raw.append((kind, sample.payload.to_bytes()))
        return keep

    def _decode_raw(self) -> None:
        """Store what was kept at [tick, row]; malformed traffic was the roles' to report."""
        Tick = RobotState | WheelCommand | LeaderRef
        k = self.keys
        into: dict[str, tuple[type[Tick], np.ndarray, dict[int, int], tuple[str, ...]]] = {
            k.state("*"): (RobotState, self.poses, self.row, ("x", "y", "theta")),
            k.cmd("*"): (WheelCommand, self.wheels, self.row, ("w_left", "w_right")),
            k.ref("*"): (LeaderRef, self.leaders, self.lrow, ("x", "y", "theta")),
        }
        for kind, payload in self.raw:
            model, array, row, fields = into[kind]
            try:
                m = model.model_validate_json(payload)
                array[m.tick, row[m.id]] = [getattr(m, f) for f in fields]
            except (ValueError, KeyError, IndexError):
                continue
        self.raw.clear()

    def _on_clock(self, sample: zenoh.Sample) -> None:
        try:
            m = WorldClock.model_validate_json(sample.payload.to_bytes())
        except ValueError:
            return
        self.tick = max(self.tick, m.tick)
        if m.final:
            self.final.set()

    def _on_event(self, sample: zenoh.Sample) -> None:
        try:
            e = Event.model_validate_json(sample.payload.to_bytes())
        except ValueError:
            return
        with self.lock:
            self.events.append(e)

    def _on_alive(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        with self.lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self.alive.add(key)
            else:
                self.alive.discard(key)

    def trajectory(self, last_tick: int) -> tuple[Trajectory, int]:
        """The run up to ``last_tick`` as heard; and how many robot states were not heard."""
        self._decode_raw()
        n = last_tick + 1
        poses = self.poses[:n]
        return Trajectory.from_samples(
            self.cfg, np.arange(n, dtype=np.float64) * self.cfg.run.dt, self.cfg.robot_ids,
            poses, self.wheels[: n - 1, :, 0], self.wheels[: n - 1, :, 1], self.lvs,
            self.leaders[:n]), int(np.isnan(poses[..., 0]).sum())


class _Launch:
    def __init__(self, cfg: Config, opts: UpOptions) -> None:
        self.cfg, self.opts = cfg, opts
        self.run_id = opts.run_id or new_run_id()
        self.keys = Keys(self.run_id)
        self.out = opts.out_dir or Path("runs") / f"{opts.config_path.stem}-{self.run_id}"
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        self.children: list[_Child] = []
        self.failures: list[str] = []

    def _spawn(self, name: str, role_args: list[str]) -> None:
        logs = self.out / "roles"
        log = open(logs / f"{name.replace(' ', '-')}.log", "wb")  # noqa: SIM115 (closed in stop)
        cmd = [sys.executable, "-m", "launcher.cli", *role_args, str(self.opts.config_path),
               "--connect", self.endpoint, "--run-id", self.run_id,
               "--parent-pid", str(os.getpid())]
        if self.opts.zenoh_config_file:
            cmd += ["--zenoh-config", self.opts.zenoh_config_file]
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True)
        self.children.append(_Child(name, proc, log))

    def start(self) -> None:
        awaited = []
        if self.opts.record:
            self._spawn("recorder", ["recorder", "--output", str(self.log_path)])
            awaited.append("recorder")
        if self.cfg.leaders:
            self._spawn("leader", ["leader"])
            awaited.append("leader")
        for i in self.cfg.robot_ids:
            self._spawn(f"agent {i}", ["agent", "--id", str(i)])
        self._spawn("world", ["world", "--await", ",".join(awaited),
                              "--startup-timeout", str(self.opts.startup_timeout)])

    @property
    def log_path(self) -> Path:
        return self.out / "log.mcap"

    def expected_tokens(self) -> set[str]:
        keys = {self.keys.alive("agent", i) for i in self.cfg.robot_ids}
        keys.add(self.keys.alive("world", 0))
        if self.cfg.leaders:
            keys.add(self.keys.alive("leader", 0))
        if self.opts.record:
            keys.add(self.keys.alive("recorder", 0))
        return keys

    def check_children(self) -> None:
        """Report every role that has ended, once (the world ending is the normal end)."""
        for c in self.children:
            code = c.proc.poll()
            if code is not None and not c.reported:
                c.reported = True
                if code != 0 or c.name not in ("world", "recorder"):
                    msg = f"{c.label} {_describe_exit(code)}"
                    self.failures.append(msg)
                    tqdm.write(f"error: {msg} (its output: {self.out / 'roles'})",
                               file=sys.stderr)

    def child(self, name: str) -> _Child | None:
        return next((c for c in self.children if c.name == name), None)

    def stop(self) -> None:
        """SIGINT, then SIGTERM, then SIGKILL, to each process group, with timeouts."""
        todo = [c for c in self.children if c.proc.poll() is None]
        for sig, timeout in _STOP_STEPS:
            for c in todo:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(c.proc.pid, sig)
            until = time.monotonic() + timeout
            for c in todo:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    c.proc.wait(timeout=max(0.0, until - time.monotonic()))
            todo = [c for c in todo if c.proc.poll() is None]
            if not todo:
                break
        for c in self.children:
            c.reported = c.reported or c.proc.poll() is not None
            c.log.close()


def _wait_live(launch: _Launch, obs: _Observer, timeout: float) -> bool:
    want = launch.expected_tokens()
    until = time.monotonic() + timeout
    while time.monotonic() < until:
        with obs.lock:
            if want <= obs.alive:
                return True
        launch.check_children()
        if launch.failures:
            return False
        obs.final.wait(0.05)  # wakes early only if the run is already over
    with obs.lock:
        missing = sorted(k.rsplit("/", 2)[-2] + " " + k.rsplit("/", 1)[-1]
                         for k in want - obs.alive)
    launch.failures.append(f"not live within {timeout:g} s: {', '.join(missing)}")
    return False


def _run(launch: _Launch, obs: _Observer, progress: bool) -> None:
    """Until the world ends. A recorder that fails (disk full, say) ends the run: a run
    whose log is lost is not worth going on with."""
    world, recorder = launch.child("world"), launch.child("recorder")
    steps = launch.cfg.steps
    with tqdm(total=steps, desc="swarm up", unit="tick", disable=not progress,
              leave=False) as bar:
        while world is not None and world.proc.poll() is None:
            obs.final.wait(0.2)
            bar.update(max(0, min(obs.tick, steps) - bar.n))
            launch.check_children()
            if recorder is not None and recorder.proc.poll() not in (None, 0):
                launch.failures.append("the recorder failed: run stopped, the log is "
                                       "readable up to its last flushed chunk")
                break
    launch.check_children()


def _trajectory(launch: _Launch, obs: _Observer, last: int) -> tuple[Trajectory, int, str]:
    """The run read back from its log when there is one (as `swarm log info` does), else as
    the launcher heard it; with the number of robot-state samples missing, and the source."""
    if not launch.opts.record:
        traj, missing = obs.trajectory(last)
        return traj, missing, "what the launcher heard"
    from recorder.analysis import trajectory_of
    from recorder.logfile import read_log
    from recorder.loginfo import trajectory_topic

    traj = trajectory_of(read_log(launch.log_path, keep=trajectory_topic), launch.cfg)
    return traj, (last + 1 - len(traj.t)) * len(launch.cfg.robots), "the log"


class LaunchError(Exception):
    """The run cannot start (its output directory, say); the message says why."""


def up(cfg: Config, opts: UpOptions) -> int:
    """Run the distributed system for the config; returns the exit code."""
    launch = _Launch(cfg, opts)
    try:
        (launch.out / "roles").mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=launch.out).close()
    except OSError as err:
        raise LaunchError(f"--out {launch.out}: cannot write ({err.strerror})") from None
    router = open_session(zenoh_config(mode="router", endpoint=launch.endpoint,
                                       overrides=_ROUTER_ADMIN | cfg.zenoh,
                                       config_file=opts.zenoh_config_file))
    try:
        return _up(launch, router)
    finally:
        router.close()


def _up(launch: _Launch, router: zenoh.Session) -> int:
    cfg, opts = launch.cfg, launch.opts
    obs = _Observer(cfg, router, launch.keys, collect=not opts.record)
    progress = sys.stderr.isatty() if opts.progress is None else opts.progress

    def on_term(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, on_term)
    interrupted = False
    try:
        launch.start()
        print(f"run {launch.run_id}: {len(launch.children)} processes on {launch.endpoint} "
              f"({cfg.run.mode.value}); output in {launch.out}", flush=True)
        if _wait_live(launch, obs, opts.startup_timeout):
            print(f"all {len(launch.expected_tokens())} roles live", flush=True)
            _run(launch, obs, progress)
        recorder = launch.child("recorder")
        if recorder is not None and obs.final.is_set():
            # It finishes its file by itself once it has recorded the world's final clock.
            with contextlib.suppress(subprocess.TimeoutExpired):
                recorder.proc.wait(timeout=_RECORDER_FINISH_TIMEOUT)
    except KeyboardInterrupt:
        interrupted = True
        print("interrupted: stopping every role", file=sys.stderr)
    finally:
        launch.stop()
        signal.signal(signal.SIGTERM, previous)
    launch.check_children()
    last = max(0, min(obs.tick, cfg.steps))
    traj_path = launch.out / "trajectory.npz"
    try:
        traj, missing, source = _trajectory(launch, obs, last)
    except LogError as err:
        launch.failures.append(f"cannot read the run back: {err}")
    else:
        try:
            traj.save(traj_path)
        except OSError as err:
            launch.failures.append(f"{traj_path}: cannot write ({err.strerror})")
        if len(traj.t) > 1:
            print(format_summary(summarize(traj)))
        if missing:
            print(f"warning: {missing} robot-state samples are missing from {source}")
    counts: dict[EventKind, int] = {}
    for e in obs.events:
        counts[e.kind] = counts.get(e.kind, 0) + 1
    if counts:
        print("events: " + ", ".join(f"{k.value} {n}" for k, n in sorted(counts.items())))
    if cfg.run.mode is Mode.LOCKSTEP and last < cfg.steps:
        print(f"run ended at tick {last} of {cfg.steps}")
    if opts.record:
        print(f"log: {launch.log_path}")
    if traj_path.exists():
        print(f"trajectories: {traj_path}")
    if interrupted:
        return 130
    for f in launch.failures:
        print(f"error: {f}", file=sys.stderr)
    return 1 if launch.failures or last < cfg.steps else 0
