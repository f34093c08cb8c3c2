"""One harness for every run the benchmark measures: a generated config (:func:`write_config`)
run by one :class:`Side` — ``swarm up`` or the bare baseline, in one of their variants —
through :func:`run`, which starts its processes, listens on the run's router (an
:class:`Observer`), takes CPU snapshots, a memory sample or a profile while it goes, stops
it and returns what was heard (:class:`RunResult`).

Every process started here is stopped by its pid (:func:`bus.process.stop_escalating`, as
``swarm up`` stops its roles); :class:`Quiet` waits before each run for other load to drop.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import secrets
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import psutil

from bus.access import client_auth, read_credentials
from bus.cmdline import RoleArgs
from bus.link import Link, OnStamped
from bus.process import stop_escalating
from bus.session import connect_retry, free_port
from launcher.registry import ROLES
from launcher.secrets import OBSERVER, credentials_file
from swarm.config.generate import generate_config
from swarm.config.model import Config, Mode, load_config
from swarm.wire.cells import cell_size
from swarm.wire.codec import decode_any
from swarm.wire.keys import Keys

from . import measure
from .bare import LOWLATENCY, BarePlan
from .measure import CpuSnapshot, Heard, Pids, Topic
from .results import CpuUsage, Profiled, RoleMemory, RunSummary

ROOT = Path(__file__).resolve().parent.parent
PY = sys.executable
SWARM = str(Path(PY).with_name("swarm"))
BARE = (PY, "-m", "bench.bare")
Profiler = Callable[[Pids, Pids], Profiled]
"""Profiles a running run: (its roles, the other processes) -> the recordings."""

_ROLE_OF_MODULE = {spec.module: spec.name for spec in ROLES}
_ENDPOINT = re.compile(r" (?:on|connected to) (tcp/[0-9.]+:\d+)")


@dataclass(frozen=True)
class BenchConfig:
    """A generated config on disk, the validated :class:`Config` and the bare run's plan."""

    path: Path
    cfg: Config
    plan: BarePlan
    made: dict[str, Any]
    """:func:`write_config`'s arguments, so a variant can change one."""

    def variant(self, tag: str, **changes: Any) -> BenchConfig:
        """The same config, ``changes`` made (``realtime`` entries are added to these)."""
        made = self.made | changes
        if "realtime" in changes:
            made["realtime"] = (self.made["realtime"] or {}) | changes["realtime"]
        return write_config(self.path.with_name(f"{self.path.stem}_{tag}.toml"), **made)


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
    cfg = load_config(path)
    plan = BarePlan(
        ids=cfg.robot_ids, starts={r.id: (r.start[0], r.start[1], r.start[2]) for r in cfg.robots},
        dt=cfg.run.dt, steps=cfg.steps, lockstep=cfg.run.mode is Mode.LOCKSTEP,
        R_s=cfg.potential.R_s, v_max=cfg.robot.max_speed,
        cell_size=cell_size(cfg.potential.R_s, cfg.robot.max_speed, cfg.run.dt),
        deadline=cfg.lockstep.deadline, time_scale=cfg.realtime.time_scale,
        control_rate=cfg.realtime.control_rate, peer_timeout=cfg.realtime.peer_timeout)
    return BenchConfig(path, cfg, plan, {"n": n, "spacing": spacing, "duration": duration,
                                         "seed": seed, "realtime": realtime,
                                         "zenoh_table": zenoh_table})


@dataclass(frozen=True)
class Side:
    """What runs: ``swarm up`` (``bare`` False) or the bare baseline, and the variant."""

    bare: bool = False
    flags: tuple[str, ...] = ()
    """The baseline's flags (``bench.bare``); for ``swarm up``, its own (``--insecure``)."""
    own_router: bool = False
    """``swarm up`` joins a ``swarm router`` of its own (as across hosts) instead of the
    world's session being the router."""
    record: bool = False
    """``swarm up`` with its recorder (its default) instead of ``--no-record``."""
    config: dict[str, Any] = field(default_factory=dict)
    """Changes to the config (:meth:`BenchConfig.variant`), e.g. a [zenoh] table."""

    @property
    def overrides(self) -> dict[str, Any]:
        """What the observer's session must share with the run's (the transport)."""
        ll = "--lowlatency" in self.flags or self.config.get("zenoh_table") == LOWLATENCY
        return dict(LOWLATENCY) if ll else {}


@dataclass
class Quiet:
    """Before each run, wait (up to ``max_wait`` s) until other work uses < ``threshold`` cores:
    others may run tests on the same cores. Each run also reports the foreign load in its
    own window (``cores_busy_foreign``)."""

    max_wait: float = 60.0
    threshold: float = 0.3
    log: list[float] = field(default_factory=list)  # the load (cores) before each run

    def wait(self) -> None:
        """Wait (up to ``max_wait``) until the machine's other work has quietened, so a run is not
        measured in another's wake."""
        until = time.monotonic() + self.max_wait
        while True:
            busy = psutil.cpu_percent(interval=0.5) / 100 * (os.cpu_count() or 1)
            if busy < self.threshold or time.monotonic() > until:
                self.log.append(round(busy, 2))
                return


@contextlib.contextmanager
def busy_load(n: int) -> Iterator[None]:
    """``n`` CPU-bound processes while the block runs (``python -m bench --load N``): a busy
    machine anyone can reproduce. Each dies with the bench, however it ends."""
    burn = f"from bus.process import die_with_parent\ndie_with_parent({os.getpid()})\nwhile 1: pass"
    procs = [subprocess.Popen([PY, "-c", burn]) for _ in range(n)]
    try:
        yield
    finally:
        stop_escalating(procs)


class Observer:
    """A client :class:`~bus.link.Link` on the run's router whose callbacks only timestamp
    and store (a clock read, the router's stamp and an append; no key parsing, no admission
    checks), so that it does not delay what it measures."""

    def __init__(self, endpoint: str, overrides: dict[str, Any], *, keys: Keys,
                 topics: Iterable[Topic]) -> None:
        # a router busy starting fifty roles can miss a first connection attempt
        self.link = Link.open(mode="client", endpoint=endpoint,
                              overrides=overrides | connect_retry(5.0))
        self.heard = {t: Heard() for t in {*topics, Topic.CLOCK}}
        self.last_tick = -1
        exprs = {Topic.CLOCK: keys.clock, Topic.STATE: keys.state("*"), Topic.CMD: keys.cmd("*"),
                 Topic.POSE: keys.all_poses, Topic.STATUS: keys.status("*")}
        for t in self.heard:
            self.link.subscribe_stamped(exprs[t], self._store(t))

    def _store(self, topic: Topic) -> OnStamped:
        buf, clock, now = self.heard[topic].raw, topic is Topic.CLOCK, time.perf_counter

        def on_stamped(key: str, payload: bytes, stamp: int | None) -> None:
            buf.append((now(), key, payload, stamp))
            if clock:  # the one parse done in a callback: a ~40-byte message per tick
                self.last_tick = max(self.last_tick, decode_any(payload)["tick"])

        return on_stamped


class _Proc:
    """A child process whose output lines are kept, with their times, as they come."""

    def __init__(self, cmd: Sequence[str]) -> None:
        self.name = " ".join(cmd[:4])
        self.popen = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                      stdin=subprocess.DEVNULL, cwd=ROOT)
        self.lines: list[tuple[float, str]] = []
        self.endpoint: str | None = None
        self._said = threading.Event()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.popen.stdout is not None
        for raw in iter(self.popen.stdout.readline, b""):
            self.lines.append((time.perf_counter(), line := raw.decode(errors="replace").rstrip()))
            if self.endpoint is None and (m := _ENDPOINT.search(line)):
                self.endpoint = m.group(1)
                self._said.set()
        self._said.set()

    def listening(self, timeout: float = 30) -> str:
        """The endpoint it printed it is on (``... on tcp/host:port``), once it did."""
        self._said.wait(timeout)
        if self.endpoint is None:
            raise RuntimeError(f"{self.name} printed no endpoint: "
                               + " | ".join(x for _, x in self.lines[-8:]))
        return self.endpoint

    def text(self) -> list[str]:
        self._reader.join(5)
        return [x for _, x in self.lines]


def _role_of(proc: psutil.Process) -> str | None:
    """What a process of a run is: the registry's name of a role (``python -m <module>``),
    ``world`` or ``agent`` for the baseline's (``python -m bench.bare <role>``)."""
    with contextlib.suppress(psutil.Error, IndexError):
        cmd = proc.cmdline()
        if "-m" in cmd[:-1]:
            module = cmd[cmd.index("-m") + 1]
            return cmd[cmd.index("-m") + 2] if module == BARE[2] else \
                _ROLE_OF_MODULE.get(module, "other")
    return None


@dataclass
class RunResult:
    """One run, as measured (``clock``: its world/clock's tick rate)."""

    heard: dict[Topic, Heard]
    clock: RunSummary
    cpu: CpuUsage | None
    memory: dict[str, RoleMemory]
    profile: Profiled | None
    steal: float | None
    timed_out: bool
    rc: int | None
    stdout: list[str]  # swarm up's, or the bare world's
    startup_s: float | None = None  # from starting swarm up to its "all N roles live"
    wall_ticks_per_s: float | None = None  # ticks / ("all N roles live" -> final clock)
    trajectory: Path | None = None  # swarm up's
    results: list[dict[str, Any]] = field(default_factory=list)  # the bare RESULT lines


class _Launch:
    """The processes of one run by one side, and how to join it."""

    def __init__(self, bc: BenchConfig, side: Side, run_id: str, out: Path) -> None:
        self.bc, self.side, self.run_id, self.out = bc, side, run_id, out
        self.procs: list[_Proc] = []
        self.router: Link | None = None
        self.overrides = side.overrides
        self.expected = len(bc.plan.ids) + 1 + side.record  # agents, world, recorder (no leader)
        self._roles: Pids = {}

    def start(self, cmd: Sequence[str], main: bool = False) -> _Proc:
        """Start one process (``main``: the one whose end is the run's: swarm up, the bare
        world)."""
        p = _Proc(cmd)
        if main:
            self.main = p
            self.procs.insert(0, p)
        else:
            self.procs.append(p)
        return p

    def open(self, replay: Path | None) -> str:
        """Start what listens before the observer joins (the endpoint it joins); :meth:`go`
        starts the rest once it has (the bare agents, and world: no tick goes unheard)."""
        self.later: list[tuple[list[str], bool]] = []
        if self.side.bare:
            self.root = os.getpid()  # the bare processes are the bench's own children
            plan = self.bc.plan.dump(self.bc.path.with_suffix(".plan.json"))
            endpoint = f"tcp/127.0.0.1:{free_port()}"
            flags = [x for x in self.side.flags if x != "--listen"]

            def bare(role: str, i: int = 0) -> list[str]:
                args = RoleArgs(endpoint=endpoint, run_id=self.run_id, id=i, input=str(plan))
                return [*BARE, role, *args.argv(), *flags]

            world = [*bare("world"), *(["--replay", str(replay)] if replay else [])]
            agents = [bare("agent", i) for i in self.bc.plan.ids]
            self.later = [(a, False) for a in agents]
            if "--listen" in self.side.flags:
                self.others = {self.root: "bench (observer)"}
                return self.start([*world, "--listen"], main=True).listening()
            self.others = {self.root: "bench (router + observer)"}
            self.router = Link.open(mode="router", endpoint=endpoint, overrides=self.overrides)
            # swarm up's router session also subscribes to the clock: so does this one
            self.router.subscribe(Keys(self.run_id).clock, lambda key, payload: None)
            self.later.append((world, True))
            return endpoint
        # swarm up writes a run's secrets under --out; swarm secrets beside it
        own, out = self.side.own_router, self.out
        sec = out.with_name(out.name + "_secrets") if own else out / "secrets"
        for d in (out, sec):
            shutil.rmtree(d, ignore_errors=True)
        cmd = [SWARM, "up", str(self.bc.path), *([] if self.side.record else ["--no-record"]),
               "--out", str(out), "--run-id", self.run_id, "--no-progress", *self.side.flags]
        if own:
            subprocess.run([SWARM, "secrets", str(self.bc.path), "--run-id", self.run_id, "-o",
                            str(sec)], check=True, capture_output=True, cwd=ROOT)
            router = self.start([SWARM, "router", str(self.bc.path), "--listen",
                                 f"tcp/127.0.0.1:{free_port()}", "--run-id", self.run_id,
                                 "--secrets", str(sec)])
            cmd += ["--connect", router.listening(), "--secrets", str(sec)]
        self.t0 = time.perf_counter()
        self.root = self.start(cmd, main=True).popen.pid
        self.others = {self.root: "launcher", os.getpid(): "bench (observer)"}
        endpoint = self.main.listening()
        if "--insecure" not in self.side.flags:  # the read-only observer's credentials
            self.overrides |= client_auth(read_credentials(credentials_file(sec, OBSERVER)))
        return endpoint

    def go(self) -> None:
        for cmd, main in self.later:
            self.start(cmd, main)

    def roles(self) -> Pids:
        """The run's role processes: swarm up's children, or the bare processes."""
        if len(self._roles) < self.expected:
            with contextlib.suppress(psutil.Error):
                self._roles = {c.pid: role for c in psutil.Process(self.root).children(True)
                               if (role := _role_of(c)) is not None}
        return self._roles

    def finish(self, r: RunResult) -> None:
        """What swarm up printed (start-up, events), or what the bare processes did."""
        if not self.side.bare:
            live = next((t for t, x in self.main.lines if re.match(r"all \d+ roles live", x)),
                        None)
            if live is not None:
                r.startup_s = live - self.t0
                if (final := measure.final_clock(r.heard[Topic.CLOCK])) is not None:
                    r.wall_ticks_per_s = self.bc.plan.steps / (final - live)
            r.trajectory = self.out / "trajectory.npz"
        for p in self.procs if self.side.bare else ():
            lines, rc = p.text(), p.popen.returncode
            got = [decode_any(x[7:]) for x in lines if x.startswith("RESULT ")]
            if rc not in (0, None) and not any(x.get("pid") == p.popen.pid for x in got):
                got.append({"pid": p.popen.pid, "error": "\n".join(lines)[-2000:], "rc": rc})
            r.results += got


def run(bc: BenchConfig, side: Side, out: Path, topics: Iterable[Topic] = (), *, quiet: Quiet,
        timeout: float = 400, replay: Path | None = None, mem_at: float | None = None,
        cpu: bool = True, profile: tuple[float, Profiler] | None = None) -> RunResult:
    """One run of ``bc`` by ``side`` (``out``: swarm up's ``--out``; ``replay``: the poses the
    bare world publishes, else its robots stay at their starts), stopped after ``timeout``
    s. While it goes (at fractions of its ticks): with ``cpu``, CPU snapshots at 15 % and
    85 %; a memory sample at ``mem_at``; the profile at its fraction, then the run stops."""
    if side.config:
        bc = bc.variant(out.name, **side.config)
    run_id = ("bare" if side.bare else "bench") + secrets.token_hex(3)
    quiet.wait()
    launch = _Launch(bc, side, run_id, out)
    times0, timed_out, obs = psutil.cpu_times(), False, None
    marks: list[tuple[int, CpuSnapshot | None]] = []
    memory: dict[str, RoleMemory] = {}
    profiled: Profiled | None = None
    try:
        obs = Observer(launch.open(replay), launch.overrides, keys=Keys(run_id), topics=topics)
        launch.go()
        until = time.monotonic() + timeout
        while launch.main.popen.poll() is None and profiled is None:
            if timed_out := time.monotonic() > until:
                break
            time.sleep(0.05)
            tick, roles = obs.last_tick, launch.roles()
            done, every = max(0, tick) / bc.plan.steps, roles | launch.others
            if cpu and len(marks) < 2 and len(roles) >= 2 and done >= (0.15, 0.85)[len(marks)]:
                marks.append((tick, measure.cpu_snapshot(every)))
            if mem_at is not None and not memory and done >= mem_at:
                memory = measure.memory_by_role(every)
            if profile is not None and done >= profile[0]:
                profiled = profile[1](roles, launch.others)
    finally:
        stop_escalating([p.popen for p in launch.procs])
        for link in (None if obs is None else obs.link, launch.router):
            if link is not None:
                link.close()
    (k0, a), (k1, b) = marks if len(marks) == 2 else [(0, None), (0, None)]
    r = RunResult(heard=obs.heard, clock=measure.clock_stats(obs.heard[Topic.CLOCK],
                                                             bc.plan.steps),
                  cpu=measure.cpu_per_tick(a, b, k1 - k0) if a and b else None, memory=memory,
                  profile=profiled, steal=measure.steal_share(times0, psutil.cpu_times()),
                  timed_out=timed_out, rc=launch.main.popen.returncode,
                  stdout=launch.main.text())
    launch.finish(r)
    return r
