"""Starting and stopping the runs the benchmark measures, and listening to them.

- :func:`write_config`: a ``swarm gen`` config, validated, with the values a run is measured
  by (steps, dt, R_s, v_max, cell size) read from it (:class:`BenchConfig`);
- :func:`run_swarm_up`: one real ``swarm up --no-record`` run;
- :func:`run_bare`: the baseline, ``python -m bench.bare`` world + one process per agent,
  clients of a router session opened here (or, a variant, of the bare world itself);
- :class:`Observer`: a client session on the run's router that only stores what it hears;
- :class:`Hooks`: what is done while a run goes (CPU snapshots, a memory sample, py-spy);
- :class:`Quiet`: waiting, before each run, for the other load on the machine to drop.

Every process started here is stopped by its pid (SIGINT, then SIGTERM, then SIGKILL:
:func:`bus.process.stop_escalating`, as ``swarm up`` stops its roles).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import secrets
import shutil
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import psutil
import zenoh

from bus.access import client_auth, read_credentials, username
from bus.link import Link
from bus.process import stop_escalating
from bus.session import SessionError, free_port, open_session, zenoh_config
from launcher.registry import ROLES
from launcher.up import OBSERVER
from swarm.config.generate import generate_config
from swarm.config.model import Config, Mode, load_config
from swarm.wire.cells import cell_size
from swarm.wire.codec import decode_any
from swarm.wire.keys import Keys

from .measure import (
    CpuSnapshot,
    CpuUsage,
    Heard,
    MemorySample,
    TickStats,
    Topic,
    clock_stats,
    cpu_per_tick,
    cpu_snapshot,
    sample_memory,
)
from .plan import LOWLATENCY, BarePlan
from .pyspy import Profiled

__all__ = [
    "LOWLATENCY",
    "ROOT",
    "BenchConfig",
    "Hooks",
    "Observer",
    "Quiet",
    "RunResult",
    "bare_plan",
    "run_bare",
    "run_swarm_up",
    "write_config",
]

ROOT = Path(__file__).resolve().parent.parent
PY = sys.executable
SWARM = str(Path(PY).with_name("swarm"))
BARE = (PY, "-m", "bench.bare")
Json = dict[str, Any]
Pids = dict[int, str]
"""pid -> what it is ("agent", "world", "launcher", ...)."""

_ROLE_OF_MODULE = {spec.module: spec.name for spec in ROLES}


# ----------------------------------------------------------------------------- configs


@dataclass(frozen=True)
class BenchConfig:
    """A generated config on disk and the validated :class:`~swarm.config.model.Config` it holds."""

    path: Path
    cfg: Config

    @property
    def n(self) -> int:
        return len(self.cfg.robots)

    @property
    def steps(self) -> int:
        return self.cfg.steps

    @property
    def dt(self) -> float:
        return self.cfg.run.dt

    @property
    def R_s(self) -> float:
        return self.cfg.potential.R_s

    @property
    def v_max(self) -> float:
        return self.cfg.robot.max_speed

    @property
    def cell_size(self) -> float:
        return cell_size(self.R_s, self.v_max, self.dt)

    def ticks(self, seconds: float) -> int:
        """Ticks in ``seconds`` of simulated time."""
        return round(seconds / self.dt)


def write_config(path: Path, n: int, *, spacing: float, duration: float, seed: int,
                 realtime: dict[str, float] | None = None,
                 zenoh_table: dict[str, Any] | None = None) -> BenchConfig:
    """``swarm gen`` text for n robots, optionally in realtime mode and with a [zenoh] table."""
    text = generate_config(n, seed=seed, spacing=spacing, groups=1, gap=0.0,
                           duration=duration, leader=False,
                           argv=f"{n} --seed {seed} --spacing {spacing:g} "
                                f"--duration {duration:g} (python -m bench)")
    if realtime is not None:
        text = re.sub(r'^mode = "lockstep"$', f'mode = "{Mode.REALTIME.value}"', text,
                      flags=re.M)
        text += "\n[realtime]\n" + "".join(f"{k} = {v}\n" for k, v in realtime.items())
    if zenoh_table:
        text += "\n[zenoh]\n" + "".join(f"{json.dumps(k)} = {json.dumps(v)}\n"
                                         for k, v in zenoh_table.items())
    path.write_text(text)
    return BenchConfig(path, load_config(path))


def bare_plan(bc: BenchConfig) -> BarePlan:
    cfg = bc.cfg
    return BarePlan(
        ids=cfg.robot_ids,
        starts={r.id: (r.start[0], r.start[1], r.start[2]) for r in cfg.robots},
        dt=bc.dt, steps=bc.steps, lockstep=cfg.run.mode is Mode.LOCKSTEP, R_s=bc.R_s,
        v_max=bc.v_max, cell_size=bc.cell_size, deadline=cfg.lockstep.deadline,
        time_scale=cfg.realtime.time_scale, control_rate=cfg.realtime.control_rate,
        peer_timeout=cfg.realtime.peer_timeout)


# ----------------------------------------------------------------------------- quiet


@dataclass
class Quiet:
    """Before each run, wait (up to ``max_wait`` s) until other work uses < ``threshold`` cores.

    Others may run tests on the same cores; a run started meanwhile measures them too. Each
    run also reports the foreign load during its own window (``cores_busy_foreign``).
    """

    max_wait: float = 60.0
    threshold: float = 0.3
    log: list[float] = field(default_factory=list)
    """The load (cores) seen in the last 0.5 s before each run."""

    def wait(self) -> float:
        ncpu = os.cpu_count() or 1
        until = time.monotonic() + self.max_wait
        while True:
            busy = psutil.cpu_percent(interval=0.5) / 100 * ncpu
            if busy < self.threshold or time.monotonic() > until:
                self.log.append(round(busy, 2))
                return busy


class Steal:
    """The share of the machine's CPU time its host took back (``steal`` in /proc/stat: a
    virtual machine's vCPU waiting for a physical core) between :meth:`start` and
    :meth:`share`: a stall no process of the run could have caused shows here."""

    def __init__(self) -> None:
        self._t0 = psutil.cpu_times()

    def share(self) -> float | None:
        """Steal over all CPU time since the start (None where the OS does not count it)."""
        t1 = psutil.cpu_times()
        # guest time is counted in user (and guest_nice in nice) already: not twice
        total = sum(_own(t1)) - sum(_own(self._t0))
        if not hasattr(t1, "steal") or total <= 0:
            return None
        return (t1.steal - self._t0.steal) / total


def _own(t: Any) -> list[float]:
    """The fields of ``psutil.cpu_times()`` that do not overlap (guest is inside user)."""
    return [v for k, v in t._asdict().items() if k not in ("guest", "guest_nice")]


@contextlib.contextmanager
def busy_load(n: int) -> Iterator[list[subprocess.Popen[bytes]]]:
    """``n`` CPU-bound processes for as long as the block runs: a machine made busy in a way
    anyone can reproduce (``python -m bench --load N``), as a lab laptop or a robot's onboard
    computer is while other work runs. Each dies with the bench, however the bench ends
    (a SIGTERM runs no ``finally``)."""
    burn = ("from bus.process import die_with_parent\n"
            f"die_with_parent({os.getpid()})\n"
            "while True: pass")
    procs = [subprocess.Popen([sys.executable, "-c", burn]) for _ in range(n)]
    try:
        yield procs
    finally:
        stop_escalating(procs)


# ----------------------------------------------------------------------------- observer


def _connect(endpoint: str, overrides: dict[str, Any] | None, attempts: int = 5) -> zenoh.Session:
    """A client session of the run's router; retried, since a router whose machine is busy
    starting some fifty role processes can miss a connection attempt."""
    for attempt in range(attempts):
        try:
            return open_session(zenoh_config(mode="client", endpoint=endpoint,
                                             overrides=overrides))
        except SessionError:
            if attempt == attempts - 1:
                raise
            time.sleep(1.0)
    raise AssertionError("unreachable")


class Observer:
    """A Zenoh client session whose callbacks only timestamp and store raw payloads.

    It opens its session with :mod:`bus.session` but subscribes on Zenoh directly, so that a
    callback is a perf-counter read, the router's stamp and an append, and nothing else (no
    key parsing, no admission checks): the observer must not delay what it measures.
    """

    def __init__(self, endpoint: str, keys: Keys, topics: Iterable[Topic],
                 overrides: dict[str, Any] | None = None) -> None:
        self.session = _connect(endpoint, overrides)
        self.heard: dict[Topic, Heard] = {t: Heard() for t in {*topics, Topic.CLOCK}}
        self.last_tick = -1
        self.final = threading.Event()
        exprs = {Topic.CLOCK: keys.clock, Topic.STATE: keys.state("*"),
                 Topic.CMD: keys.cmd("*"), Topic.POSE: keys.all_poses,
                 Topic.STATUS: keys.status("*")}
        self._subs = [self.session.declare_subscriber(exprs[t], self._store(t))
                      for t in self.heard]

    def _store(self, topic: Topic) -> Callable[[zenoh.Sample], None]:
        buf = self.heard[topic].raw
        clock = topic is Topic.CLOCK
        now = time.perf_counter

        def cb(sample: zenoh.Sample) -> None:
            t = now()
            b = sample.payload.to_bytes()
            ts = sample.timestamp
            buf.append((t, str(sample.key_expr), b,
                        None if ts is None else ts.get_time_as_ntp64().as_nanos()))
            if clock:  # the one parse done in a callback: a ~40-byte message per tick
                m = decode_any(b)
                self.last_tick = max(self.last_tick, m["tick"])
                if m.get("final"):
                    self.final.set()

        return cb

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()
        self.session.close()


# ----------------------------------------------------------------------------- hooks

ProfileFn = Callable[[Pids, Pids], Profiled]
"""Profiles the run's roles (first) and the other processes (second) while it goes."""


class Hooks:
    """Things done while a run is going: CPU snapshots, a memory sample, a profile."""

    def __init__(self, mem_at: float | None = 0.5, *,
                 cpu_at: tuple[float, float] | None = (0.15, 0.85),
                 profile_at: float | None = None, profiler: ProfileFn | None = None,
                 stop_after_profile: bool = False) -> None:
        """``mem_at``, ``cpu_at``, ``profile_at``: fractions of the run's ticks."""
        self.mem_at, self.cpu_at = mem_at, cpu_at
        self.profile_at, self.profiler = profile_at, profiler
        self.stop_after_profile = stop_after_profile
        self.cpu_marks: list[tuple[int, CpuSnapshot]] = []
        self.memory: list[MemorySample] = []
        self.profiled: Profiled | None = None

    @property
    def done(self) -> bool:
        """True when the run may be stopped early (it was only started to be profiled)."""
        return self.stop_after_profile and self.profiled is not None

    def poll(self, progress: float, tick: int, roles: Pids, others: Pids) -> None:
        """``roles``: the run's role processes; ``others``: the launcher, this process."""
        every = roles | others
        if (self.cpu_at is not None and len(self.cpu_marks) < 2 and len(roles) >= 2
                and progress >= self.cpu_at[len(self.cpu_marks)]):
            self.cpu_marks.append((tick, cpu_snapshot(every)))
        if self.mem_at is not None and not self.memory and progress >= self.mem_at:
            self.memory = sample_memory(every)
        if (self.profiler is not None and self.profile_at is not None
                and self.profiled is None and progress >= self.profile_at):
            self.profiled = self.profiler(roles, others)

    def cpu(self) -> CpuUsage | None:
        if len(self.cpu_marks) < 2:
            return None
        (k0, a), (k1, b) = self.cpu_marks
        return cpu_per_tick(a, b, k1 - k0)


# ----------------------------------------------------------------------------- runs


@dataclass
class RunResult:
    """One run (``swarm up`` or the baseline), as measured."""

    config: Path
    run_id: str
    heard: dict[Topic, Heard]
    clock: TickStats
    cpu: CpuUsage | None
    memory: list[MemorySample]
    profile: Profiled | None
    foreign_cores_before: float
    steal: float | None = None
    """The host's steal over the run (:class:`Steal`)."""
    rc: int | None = None
    """swarm up's exit code (None: the baseline)."""
    stdout: list[str] = field(default_factory=list)
    startup_s: float | None = None
    """From starting ``swarm up`` to its "all N roles live" line."""
    wall_ticks_per_s: float | None = None
    """Ticks over the wall time from "all N roles live" to the final clock."""
    trajectory: Path | None = None
    events: str = ""
    results: list[Json] = field(default_factory=list)
    """The baseline processes' RESULT lines (and the output of any that failed)."""
    timed_out: bool = False


def role_of(proc: psutil.Process) -> str:
    """The registry's name of a role process (``python -m <module> ...``)."""
    try:
        cmd = proc.cmdline()
    except psutil.Error:
        return "?"
    if "-m" in cmd[:-1]:
        return _ROLE_OF_MODULE.get(cmd[cmd.index("-m") + 1], "other")
    return "other"


def _read_lines(stream: IO[bytes], lines: list[tuple[float, str]], endpoint: list[str],
                got: threading.Event) -> None:
    """Keep each line with its time; the first ``... on tcp/host:port`` (or ``connected to``
    it) is the endpoint."""
    for raw in iter(stream.readline, b""):
        line = raw.decode(errors="replace").rstrip()
        lines.append((time.perf_counter(), line))
        m = re.search(r" (?:on|connected to) (tcp/[0-9.]+:\d+)", line)
        if m and not endpoint:
            endpoint.append(m.group(1))
            got.set()
    got.set()


def _observer_auth(secrets_dir: Path) -> dict[str, Any]:
    """The Zenoh overrides that admit the observer to a run: the read-only observer member's
    credentials (``swarm up`` writes them under the run's directory before its router opens,
    and removes them when the run ends; ``swarm secrets`` writes them for a standalone
    router)."""
    return client_auth(read_credentials(secrets_dir / f"{username(*OBSERVER)}.json"))


def _standalone_router(bc: BenchConfig, run_id: str, secrets_dir: Path
                       ) -> tuple[subprocess.Popen[bytes], str]:
    """``swarm secrets`` then ``swarm router`` on a free loopback port, as across hosts;
    the router process and its endpoint, once it says it listens."""
    subprocess.run([SWARM, "secrets", str(bc.path), "--run-id", run_id, "-o", str(secrets_dir)],
                   check=True, capture_output=True, cwd=ROOT)
    router = _popen([SWARM, "router", str(bc.path), "--listen",
                     f"tcp/127.0.0.1:{free_port()}", "--run-id", run_id,
                     "--secrets", str(secrets_dir)])
    assert router.stdout is not None
    for raw in iter(router.stdout.readline, b""):
        m = re.search(r" on (tcp/[0-9.]+:\d+)", raw.decode(errors="replace"))
        if m:
            return router, m.group(1)
    stop_escalating([router])
    raise RuntimeError("swarm router exited before it listened")


def _popen(cmd: Sequence[str]) -> subprocess.Popen[bytes]:
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, cwd=ROOT)


def run_swarm_up(bc: BenchConfig, out: Path, topics: Iterable[Topic], hooks: Hooks,
                 timeout: float, quiet: Quiet,
                 overrides: dict[str, Any] | None = None, *,
                 router_of_its_own: bool = False, insecure: bool = False, record: bool = False
                 ) -> RunResult:
    """One real ``swarm up --no-record`` run (``record``: with its recorder, as ``swarm up``
    runs by default), watched by an observer session. With
    ``router_of_its_own`` the run joins a ``swarm router`` (the topology across hosts)
    instead of the world's session being the router; the observer joins that router.
    ``insecure``: ``swarm up --insecure`` (no credentials, no access rules), to measure what
    they cost."""
    run_id = "bench" + secrets.token_hex(3)
    # swarm up writes a run's secrets under --out; for a router of its own, swarm secrets
    # writes them beside it.
    secrets_dir = out.with_name(out.name + "_secrets") if router_of_its_own else out / "secrets"
    for d in (out, secrets_dir):
        if d.exists():
            shutil.rmtree(d)
    before = quiet.wait()
    cmd = [SWARM, "up", str(bc.path), *([] if record else ["--no-record"]), "--out", str(out),
           "--run-id", run_id, "--no-progress"]
    router: subprocess.Popen[bytes] | None = None
    if router_of_its_own:
        router, endpoint = _standalone_router(bc, run_id, secrets_dir)
        cmd += ["--connect", endpoint, "--secrets", str(secrets_dir)]
    if insecure:
        cmd.append("--insecure")
    t_start = time.perf_counter()
    steal = Steal()
    proc = _popen(cmd)
    assert proc.stdout is not None
    lines: list[tuple[float, str]] = []
    box: list[str] = []
    got = threading.Event()
    reader = threading.Thread(target=_read_lines, args=(proc.stdout, lines, box, got),
                              daemon=True)
    reader.start()
    expected = bc.n + 1 + record  # the agents, the world, the recorder if any (no leader)
    launcher = {proc.pid: "launcher", os.getpid(): "bench (observer)"}
    obs = None
    try:
        got.wait(30)
        if not box:
            raise RuntimeError("swarm up printed no endpoint: " + " | ".join(x for _, x in lines))
        obs = Observer(box[0], Keys(run_id), topics,
                       (overrides or {}) | ({} if insecure else _observer_auth(secrets_dir)))
        roles: Pids = {}
        until = time.monotonic() + timeout
        while proc.poll() is None:
            if time.monotonic() > until:
                lines.append((time.perf_counter(), "BENCH: timeout, stopping the launcher"))
                break
            time.sleep(0.05)
            if len(roles) < expected:
                with contextlib.suppress(psutil.Error):
                    roles = {c.pid: role_of(c)
                             for c in psutil.Process(proc.pid).children(recursive=True)}
            hooks.poll(max(0, obs.last_tick) / bc.steps, obs.last_tick, roles, launcher)
            if hooks.done:
                break
    finally:
        stop_escalating([proc] if router is None else [proc, router])
        reader.join(5)
        if obs is not None:
            time.sleep(0.1)
            obs.close()
    assert obs is not None
    live_t = next((t for t, x in lines if re.match(r"all \d+ roles live", x)), None)
    clock = clock_stats(obs.heard[Topic.CLOCK], bc.steps)
    stdout = [x for _, x in lines]
    wall = None
    if live_t is not None and clock.final_clock_t is not None:
        wall = bc.steps / (clock.final_clock_t - live_t)
    return RunResult(
        config=bc.path, run_id=run_id, heard=obs.heard, clock=clock, cpu=hooks.cpu(),
        memory=hooks.memory, profile=hooks.profiled, foreign_cores_before=before,
        steal=steal.share(), rc=proc.returncode, stdout=stdout,
        startup_s=None if live_t is None else live_t - t_start, wall_ticks_per_s=wall,
        trajectory=out / "trajectory.npz",
        events=next((x for x in stdout if x.startswith("events:")), ""))


def _wait_port(endpoint: str, timeout: float = 20.0) -> bool:
    host, port = endpoint.split("/", 1)[1].rsplit(":", 1)
    until = time.monotonic() + timeout
    while time.monotonic() < until:
        try:
            with socket.create_connection((host, int(port)), timeout=0.2):
                return True
        except OSError:
            time.sleep(0.05)
    return False


def _results(procs: Iterable[subprocess.Popen[bytes]]) -> list[Json]:
    results: list[Json] = []
    for p in procs:
        text = p.stdout.read().decode(errors="replace") if p.stdout else ""
        for line in text.splitlines():
            if line.startswith("RESULT "):
                results.append(decode_any(line[7:]))
        if p.returncode not in (0, None) and not any(r.get("pid") == p.pid for r in results):
            results.append({"pid": p.pid, "error": text[-2000:], "rc": p.returncode})
    return results


def run_bare(bc: BenchConfig, replay: Path | None, topics: Iterable[Topic], hooks: Hooks,
             timeout: float, quiet: Quiet, flags: Sequence[str] = ()) -> RunResult:
    """The baseline: ``python -m bench.bare`` world + one agent per robot, clients of a
    router opened here.

    With ``--listen`` in ``flags`` (a variant) the world process is the router instead, and
    this process opens no router; the observer is then a client of the world.
    """
    run_id = "bare" + secrets.token_hex(3)
    keys = Keys(run_id)
    plan = bare_plan(bc).dump(bc.path.with_suffix(".plan.json"))
    before = quiet.wait()
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    world_router = "--listen" in flags
    overrides = LOWLATENCY if "--lowlatency" in flags else None
    router: Link | None = None
    obs: Observer | None = None
    tail = [str(plan), "--connect", endpoint, "--run-id", run_id,
            *(x for x in flags if x != "--listen")]
    world_cmd = [*BARE, "world", *tail, *(["--replay", str(replay)] if replay else []),
                 *(["--listen"] if world_router else [])]
    agents: list[subprocess.Popen[bytes]] = []
    world: subprocess.Popen[bytes] | None = None
    timed_out = False
    me = "bench (observer)" if world_router else "bench (router + observer)"
    steal = Steal()
    try:
        if world_router:
            world = _popen(world_cmd)
            if not _wait_port(endpoint):
                raise RuntimeError("bare world router did not listen")
        else:
            router = Link.open(mode="router", endpoint=endpoint, overrides=overrides)
            # The launcher's router session also subscribes to the clock; so does this one.
            router.subscribe(keys.clock, lambda key, payload: None)
        obs = Observer(endpoint, keys, topics, overrides)
        agents = [_popen([*BARE, "agent", *tail, "--id", str(i)]) for i in bc.cfg.robot_ids]
        if world is None:
            world = _popen(world_cmd)
        roles: Pids = {p.pid: "agent" for p in agents} | {world.pid: "world"}
        until = time.monotonic() + timeout
        while world.poll() is None:
            if time.monotonic() > until:
                timed_out = True
                break
            time.sleep(0.05)
            hooks.poll(max(0, obs.last_tick) / bc.steps, obs.last_tick, roles,
                       {os.getpid(): me})
            if hooks.done:
                break
    finally:
        procs = agents + ([world] if world is not None else [])
        stop_escalating(procs)
        results = _results(procs)
        time.sleep(0.1)
        if obs is not None:
            obs.close()
        if router is not None:
            router.close()
    assert obs is not None
    return RunResult(config=bc.path, run_id=run_id, heard=obs.heard,
                     clock=clock_stats(obs.heard[Topic.CLOCK], bc.steps), cpu=hooks.cpu(),
                     memory=hooks.memory, profile=hooks.profiled,
                     foreign_cores_before=before, steal=steal.share(), results=results,
                     timed_out=timed_out)
