"""One harness for every run the benchmark measures: ``swarm up`` or the bare baseline, in
any of their variants (:class:`Side`), watched by an observer session.

- :func:`write_config`: a ``swarm gen`` config, validated, with the bare baseline's
  :class:`~bench.bare.BarePlan` derived from it (:class:`BenchConfig`);
- :func:`run`: start one side's processes, listen, do what :class:`Hooks` asks while the run
  goes (CPU snapshots, a memory sample, py-spy), stop them, and return what was heard;
- :class:`Quiet`: before each run, wait for the other load on the machine to drop.

Every process started here is stopped by its pid (:func:`bus.process.stop_escalating`, as
``swarm up`` stops its roles).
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

from .bare import LOWLATENCY, BarePlan
from .measure import (
    CpuSnapshot,
    Heard,
    MemorySample,
    TickStats,
    Topic,
    clock_stats,
    cpu_per_tick,
    cpu_snapshot,
    sample_memory,
)
from .results import CpuUsage, Profiled

ROOT = Path(__file__).resolve().parent.parent
PY = sys.executable
SWARM = str(Path(PY).with_name("swarm"))
BARE = (PY, "-m", "bench.bare")
Pids = dict[int, str]
"""pid -> what it is ("agent", "world", "launcher", ...)."""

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

    def wait(self) -> float:
        until = time.monotonic() + self.max_wait
        while True:
            busy = psutil.cpu_percent(interval=0.5) / 100 * (os.cpu_count() or 1)
            if busy < self.threshold or time.monotonic() > until:
                self.log.append(round(busy, 2))
                return busy


class Steal:
    """The share of the machine's CPU time its host took back since this was made (``steal``:
    a virtual machine's vCPU waiting for a physical core): a stall no process caused."""

    def __init__(self) -> None:
        self._t0 = psutil.cpu_times()

    def share(self) -> float | None:
        t1 = psutil.cpu_times()
        # guest time is counted in user (and guest_nice in nice) already: not twice
        total = sum(v for k, v in t1._asdict().items() if k not in ("guest", "guest_nice")) \
            - sum(v for k, v in self._t0._asdict().items() if k not in ("guest", "guest_nice"))
        if not hasattr(t1, "steal") or total <= 0:
            return None
        return (t1.steal - self._t0.steal) / total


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

    def close(self) -> None:
        self.link.close()


class Hooks:
    """What is done while a run goes (``*_at``: fractions of its ticks): CPU snapshots, a
    memory sample, a profile (``profiler(roles, others)``), perhaps stopping it after that."""

    def __init__(self, mem_at: float | None = 0.5, *,
                 cpu_at: tuple[float, float] | None = (0.15, 0.85),
                 profile_at: float | None = None,
                 profiler: Callable[[Pids, Pids], Profiled] | None = None,
                 stop_after_profile: bool = False) -> None:
        self.mem_at, self.cpu_at = mem_at, cpu_at
        self.profile_at, self.profiler = profile_at, profiler
        self.stop_after_profile = stop_after_profile
        self.cpu_marks: list[tuple[int, CpuSnapshot]] = []
        self.memory: list[MemorySample] = []
        self.profiled: Profiled | None = None

    @property
    def done(self) -> bool:
        """The run may be stopped (it was only started to be profiled)."""
        return self.stop_after_profile and self.profiled is not None

    def poll(self, progress: float, tick: int, roles: Pids, others: Pids) -> None:
        every = roles | others
        if (self.cpu_at is not None and len(self.cpu_marks) < 2 and len(roles) >= 2
                and progress >= self.cpu_at[len(self.cpu_marks)]):
            self.cpu_marks.append((tick, cpu_snapshot(every)))
        if self.mem_at is not None and not self.memory and progress >= self.mem_at:
            self.memory = sample_memory(every)
        if self.profiler and self.profile_at is not None and self.profiled is None \
                and progress >= self.profile_at:
            self.profiled = self.profiler(roles, others)

    def cpu(self) -> CpuUsage | None:
        if len(self.cpu_marks) < 2:
            return None
        (k0, a), (k1, b) = self.cpu_marks
        return cpu_per_tick(a, b, k1 - k0)


@dataclass
class RunResult:
    """One run, as measured."""

    heard: dict[Topic, Heard]
    clock: TickStats
    cpu: CpuUsage | None
    memory: list[MemorySample]
    profile: Profiled | None
    steal: float | None
    timed_out: bool
    rc: int | None = None  # swarm up's exit code (None: the baseline)
    stdout: list[str] = field(default_factory=list)
    startup_s: float | None = None  # from starting swarm up to its "all N roles live"
    wall_ticks_per_s: float | None = None  # ticks / ("all N roles live" -> final clock)
    trajectory: Path | None = None
    events: str = ""
    results: list[dict[str, Any]] = field(default_factory=list)  # the bare RESULT lines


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
            line = raw.decode(errors="replace").rstrip()
            self.lines.append((time.perf_counter(), line))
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


def _role_of(proc: psutil.Process) -> str:
    """The registry's name of a role process (``python -m <module> ...``)."""
    with contextlib.suppress(psutil.Error):
        cmd = proc.cmdline()
        if "-m" in cmd[:-1]:
            return _ROLE_OF_MODULE.get(cmd[cmd.index("-m") + 1], "other")
    return "other"


class _Up:
    """``swarm up`` (with a ``swarm router`` of its own first, for that variant)."""

    def __init__(self, bc: BenchConfig, side: Side, run_id: str, out: Path) -> None:
        self.bc, self.side, self.run_id, self.out = bc, side, run_id, out
        # swarm up writes a run's secrets under --out; swarm secrets beside it
        self.secrets = out.with_name(out.name + "_secrets") if side.own_router else out / "secrets"
        self.procs: list[_Proc] = []
        self.link = None
        self._roles: Pids = {}
        self.expected = len(bc.plan.ids) + 1 + side.record  # agents, world, recorder (no leader)

    def open(self) -> tuple[str, dict[str, Any]]:
        bc, side = self.bc, self.side
        for d in (self.out, self.secrets):
            shutil.rmtree(d, ignore_errors=True)
        cmd = [SWARM, "up", str(bc.path), *([] if side.record else ["--no-record"]), "--out",
               str(self.out), "--run-id", self.run_id, "--no-progress", *side.flags]
        if side.own_router:
            subprocess.run([SWARM, "secrets", str(bc.path), "--run-id", self.run_id, "-o",
                            str(self.secrets)], check=True, capture_output=True, cwd=ROOT)
            router = _Proc([SWARM, "router", str(bc.path), "--listen",
                            f"tcp/127.0.0.1:{free_port()}", "--run-id", self.run_id,
                            "--secrets", str(self.secrets)])
            self.procs.append(router)
            cmd += ["--connect", router.listening(), "--secrets", str(self.secrets)]
        self.t0 = time.perf_counter()
        self.main = _Proc(cmd)
        self.procs.insert(0, self.main)
        self.others = {self.main.popen.pid: "launcher", os.getpid(): "bench (observer)"}
        endpoint = self.main.listening()
        if "--insecure" in side.flags:
            return endpoint, side.overrides
        # the read-only observer's credentials, which swarm up (or swarm secrets) wrote
        return endpoint, side.overrides | client_auth(read_credentials(
            credentials_file(self.secrets, OBSERVER)))

    def go(self) -> None:
        pass

    def roles(self) -> Pids:
        if len(self._roles) < self.expected:
            with contextlib.suppress(psutil.Error):
                self._roles = {c.pid: _role_of(c) for c in
                               psutil.Process(self.main.popen.pid).children(recursive=True)}
        return self._roles

    def finish(self, r: RunResult) -> None:
        r.stdout, r.rc = self.main.text(), self.main.popen.returncode
        live = next((t for t, x in self.main.lines if re.match(r"all \d+ roles live", x)), None)
        if live is not None:
            r.startup_s = live - self.t0
            if r.clock.final_clock_t is not None:
                r.wall_ticks_per_s = self.bc.plan.steps / (r.clock.final_clock_t - live)
        r.trajectory = self.out / "trajectory.npz"
        r.events = next((x for x in r.stdout if x.startswith("events:")), "")


class _Bare:
    """The baseline: ``python -m bench.bare`` world + one process per agent, clients of a
    router session opened here, or (``--listen``) of the bare world itself."""

    def __init__(self, bc: BenchConfig, side: Side, run_id: str, replay: Path | None) -> None:
        self.bc, self.side, self.keys = bc, side, Keys(run_id)
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        self.listen = "--listen" in side.flags
        plan = bc.plan.dump(bc.path.with_suffix(".plan.json"))
        self.tail = [str(plan), "--connect", self.endpoint, "--run-id", run_id,
                     *(x for x in side.flags if x != "--listen")]
        self.world = [*BARE, "world", *self.tail, *(["--replay", str(replay)] if replay else []),
                      *(["--listen"] if self.listen else [])]
        self.procs: list[_Proc] = []
        self.link: Link | None = None
        self.others = {os.getpid(): "bench (observer)" if self.listen
                       else "bench (router + observer)"}

    def open(self) -> tuple[str, dict[str, Any]]:
        if self.listen:
            self.main = _Proc(self.world)
            self.procs.append(self.main)
            return self.main.listening(), self.side.overrides
        self.link = Link.open(mode="router", endpoint=self.endpoint,
                              overrides=self.side.overrides)
        # swarm up's router session also subscribes to the clock: so does this one
        self.link.subscribe(self.keys.clock, lambda key, payload: None)
        return self.endpoint, self.side.overrides

    def go(self) -> None:
        agents = [_Proc([*BARE, "agent", *self.tail, "--id", str(i)]) for i in self.bc.plan.ids]
        if not self.listen:
            self.main = _Proc(self.world)
            self.procs.append(self.main)
        self.procs += agents
        self._roles = {p.popen.pid: "agent" for p in agents} | {self.main.popen.pid: "world"}

    def roles(self) -> Pids:
        return self._roles

    def finish(self, r: RunResult) -> None:
        for p in self.procs:
            lines = p.text()
            got = [decode_any(x[7:]) for x in lines if x.startswith("RESULT ")]
            rc = p.popen.returncode
            if rc not in (0, None) and not any(x.get("pid") == p.popen.pid for x in got):
                got.append({"pid": p.popen.pid, "error": "\n".join(lines)[-2000:], "rc": rc})
            r.results += got


def run(bc: BenchConfig, side: Side, out: Path, topics: Iterable[Topic], hooks: Hooks,
        timeout: float, quiet: Quiet, replay: Path | None = None) -> RunResult:
    """One run of ``bc`` by ``side`` (``out``: swarm up's ``--out``; ``replay``: the poses the
    bare world publishes, else its robots stay at their starts), stopped after ``timeout``
    s or once ``hooks`` are done."""
    if side.config:
        bc = bc.variant(out.name, **side.config)
    run_id = ("bare" if side.bare else "bench") + secrets.token_hex(3)
    quiet.wait()
    launch = _Bare(bc, side, run_id, replay) if side.bare else _Up(bc, side, run_id, out)
    steal, timed_out, obs = Steal(), False, None
    try:
        obs = Observer(*launch.open(), keys=Keys(run_id), topics=topics)
        launch.go()
        until = time.monotonic() + timeout
        while launch.main.popen.poll() is None and not hooks.done:
            if timed_out := time.monotonic() > until:
                break
            time.sleep(0.05)
            hooks.poll(max(0, obs.last_tick) / bc.plan.steps, obs.last_tick, launch.roles(),
                       launch.others)
    finally:
        stop_escalating([p.popen for p in launch.procs])
        if obs is not None:
            obs.close()
        if launch.link is not None:
            launch.link.close()
    r = RunResult(heard=obs.heard, clock=clock_stats(obs.heard[Topic.CLOCK], bc.plan.steps),
                  cpu=hooks.cpu(), memory=hooks.memory, profile=hooks.profiled,
                  steal=steal.share(), timed_out=timed_out)
    launch.finish(r)
    return r
