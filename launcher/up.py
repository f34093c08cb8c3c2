"""``swarm up``: one OS process per role, watched, stopped cleanly, summarised.

The launcher starts every role of the registry (:mod:`launcher.registry`) — recorder, leader,
one agent per robot, the world — each in its own process group. On one host the run's clock
(the world) is the run's Zenoh router (loopback, a free port, multicast scouting off, the
access rules and credentials the launcher wrote for it): the tick path's states and commands
are then one hop each, and the others keep trying to connect until it listens. With
``--connect`` every role is a client of a router elsewhere (``swarm router``). The launcher
joins as the run's ``launcher`` member, waits until every role has declared its liveliness
token, and the world (which also waits for the launcher's) runs the configured duration. Stopping
escalates SIGINT → SIGTERM → SIGKILL per process group with timeouts, also when the launcher
is interrupted; when it is killed outright, every role gets its spec's death signal from the
kernel (``bus.process.die_with_parent``).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import IO, Any

from tqdm import tqdm

from bus.access import AccessError, client_auth, read_credentials, tls_client, write_private
from bus.args import Member, format_members
from bus.link import Link
from bus.process import stop_escalating
from bus.session import SessionError, connect_retry, free_port
from runlog.logfile import LogError, read_metadata
from swarm.analysis.metrics import format_summary, summarize
from swarm.analysis.timing import format_timing, late_warning
from swarm.config.model import Config, FaultConfig, FaultKind, Mode, Restart
from swarm.config.overrides import Override, config_digest
from swarm.sim.trajectory import Trajectory
from swarm.wire.codec import decode, encode
from swarm.wire.keys import Keys, new_run_id
from swarm.wire.messages import Event, EventKind, MessageError, WorldClock

from .registry import ROLES, RoleSpec
from .rundir import RunDir, RunDirHeld
from .secrets import LAUNCHER, OBSERVER, credentials_file, plan_of, router_overrides, write_secrets

__all__ = ["OBSERVER", "LaunchError", "UpOptions", "up"]

# The router's admin space lets an observer see who subscribes to what (Zenoh's own view).
_ROUTER_ADMIN = {"adminspace/enabled": True, "adminspace/permissions/read": True}
_RECORDER_FINISH_TIMEOUT = 30.0


@dataclass(frozen=True)
class UpOptions:
    config_path: Path
    config_bytes: bytes | None = None
    """The bytes the config was validated from (None: read from ``config_path`` now); every
    role runs exactly these, from the copy in the run's directory (:attr:`_Launch.config`)."""
    out_dir: Path | None = None
    run_id: str | None = None
    zenoh_config_file: str | None = None
    progress: bool | None = None
    startup_timeout: float = 60.0
    record: bool = True
    roles: list[Member] | None = None
    """The members to start on this host (None: every member of the run)."""
    connect: str | None = None
    """The run's router, elsewhere (None: this launcher opens it)."""
    secrets_dir: Path | None = None
    """The run's secrets, made by ``swarm secrets`` (None: made for this run, removed after)."""
    certs_dir: Path | None = None
    """The run's certificates (``swarm certs``): mutual TLS instead of passwords."""
    insecure: bool = False
    """No credentials and no access rules on this launcher's router (to measure their cost)."""
    live: int | None = None
    """Serve the live view (Foxglove WebSocket) on this port (0: a free one; None: no)."""
    overrides: tuple[Override, ...] = ()
    """``--set``, ``--seed``, ``--duration``: set on the config file's document; every role
    is given them with the file and checks both (:func:`swarm.config.overrides.config_digest`)."""


@dataclass
class _Child:
    spec: RoleSpec
    id: int
    name: str
    """"world", "agent 3": the spec's name, with the id where the role has several."""
    proc: subprocess.Popen[bytes]
    log: IO[bytes]
    extra: list[str]
    restarts: int = 0
    reported: bool = False

    @property
    def label(self) -> str:
        return f"{self.name} (pid {self.proc.pid})"

    def errors(self, at_most: int = 5) -> list[str]:
        """The ``error:`` lines its output ends with (a role's one line per problem)."""
        try:
            lines = Path(self.log.name).read_text(errors="replace").splitlines()
        except OSError:
            return []
        return [ln for ln in lines if ln.startswith("error:")][-at_most:]


def _describe_exit(code: int) -> str:
    if code < 0:
        return f"was killed by {signal.Signals(-code).name}"
    return f"exited with code {code}"


_ERROR_LINE = re.compile(r"^(error: |[\w.]*(Error|Exception)\b)")
_TAIL = 8192
"""Bytes read from the end of a role's log to find its last error line."""


def _last_error(log: Path) -> str | None:
    """A role's own account of why it ended: the last ``error:`` line or exception line of
    its log (``error:`` dropped), or None if it wrote none."""
    try:
        with log.open("rb") as f:
            f.seek(max(0, f.seek(0, os.SEEK_END) - _TAIL))
            lines = f.read().decode("utf-8", "replace").splitlines()
    except OSError:
        return None
    found = next((ln.strip() for ln in reversed(lines) if _ERROR_LINE.match(ln.strip())), None)
    return None if found is None else found.removeprefix("error: ")


class _Observer:
    """The launcher's own subscriptions: progress, events, membership."""

    def __init__(self, cfg: Config, link: Link, keys: Keys) -> None:
        self.cfg, self.keys = cfg, keys
        self.tick = -1
        self.final = threading.Event()
        self.events: list[Event] = []
        self.alive: set[str] = set()
        self.left: set[str] = set()
        """Tokens that went while the run went (before its final clock), and have not come back."""
        self.lock = threading.Lock()
        self._subs = [
            link.subscribe(keys.clock, self._on_clock),
            link.subscribe(keys.all_events, self._on_event),
            link.watch_tokens(keys.alive_all(), self._on_alive),
        ]

    def _on_clock(self, key: str, payload: bytes) -> None:
        try:
            m = decode(WorldClock, payload, key)
        except MessageError:
            return
        self.tick = max(self.tick, m.tick)
        if m.final:
            self.final.set()

    def _on_event(self, key: str, payload: bytes) -> None:
        try:
            e = decode(Event, payload, key)
        except MessageError:
            return
        with self.lock:
            self.events.append(e)

    def announce(self, link: Link) -> None:
        """The launcher's token: a clock that waits for it starts only once this hears all."""
        self._subs.append(link.declare_token(self.keys.alive(*LAUNCHER)))

    def _on_alive(self, key: str, alive: bool) -> None:
        with self.lock:
            if alive:
                self.alive.add(key)
                self.left.discard(key)
            else:
                self.alive.discard(key)
                if not self.final.is_set():
                    self.left.add(key)


class _Launch:
    def __init__(self, cfg: Config, opts: UpOptions, roles: Sequence[RoleSpec]) -> None:
        self.cfg, self.opts = cfg, opts
        self.run_id = opts.run_id or new_run_id()
        self.keys = Keys(self.run_id)
        self.out = opts.out_dir or Path("runs") / f"{opts.config_path.stem}-{self.run_id}"
        scheme = "tls" if opts.certs_dir else "tcp"
        self.endpoint = opts.connect or f"{scheme}/127.0.0.1:{free_port()}"
        self.plan = plan_of(cfg, roles, opts.record, opts.live is not None)
        here = None if opts.roles is None else set(opts.roles)
        planned = [(s.name, i) for s, i in self.plan]
        stray = [] if here is None else sorted(here - set(planned))
        # A registry role this run has none of (a leader without [[leaders]], the recorder
        # with --no-record) is nothing to start; any other stray member is a mistake.
        absent = {s.name for s in roles} - {n for n, _ in planned}
        wrong = [(n, i) for n, i in stray if n not in absent]
        if wrong:
            raise LaunchError(
                f"--roles: {', '.join(f'{n}:{i}' for n, i in wrong)} not in this run (its "
                f"members: {', '.join(f'{n}:{i}' for n, i in planned)})")
        self.local = [(s, i) for s, i in self.plan if here is None or (s.name, i) in here]
        """The plan's members this launcher starts."""
        self.secrets = opts.secrets_dir or self.out / "secrets"
        self.children: list[_Child] = []
        self.failures: list[str] = []
        self.restarts: list[tuple[float, _Child]] = []
        """Failed roles to start again: (when, the failed child)."""
        self.restarting = False
        """Restarts apply once every role was live, until the run is being stopped."""
        self.process_faults = [(k, f) for k, f in enumerate(cfg.faults)
                               if f.kind in (FaultKind.KILL, FaultKind.PAUSE)]
        """[[faults]] this launcher injects (kill, pause), until they are done."""
        self.paused: list[tuple[int, FaultConfig, _Child]] = []
        self.router_file = self.out / "roles" / "router.json"
        """The Zenoh settings of the router the clock opens (when :attr:`clock_routes`)."""
        self.config = self.out / "config.toml"
        """The checked config's bytes, the file every role of this host reads."""
        self.config_bytes = (opts.config_bytes if opts.config_bytes is not None
                             else opts.config_path.read_bytes())
        self.lock_fd: int | None = None
        """The run directory's lock (:mod:`launcher.rundir`), inherited by every role."""

    @property
    def clock_routes(self) -> bool:
        """One host: the clock started here is the run's router (else this launcher is, or a
        router elsewhere)."""
        return self.opts.connect is None and any(s.clock for s, _ in self.local)

    def _name(self, spec: RoleSpec, i: int) -> str:
        return spec.name if spec.ids(self.cfg) == [0] else f"{spec.name} {i}"

    def _spawn(self, spec: RoleSpec, i: int, extra: list[str], restarts: int = 0) -> None:
        name = self._name(spec, i)
        log = open(self.out / "roles" / f"{name.replace(' ', '-')}.log",  # noqa: SIM115
                   "ab" if restarts else "wb")
        if self.clock_routes and spec.clock:
            where = ["--router", str(self.router_file)]
        elif self.clock_routes:
            where = ["--connect-timeout", str(self.opts.startup_timeout),
                     *self.auth_args((spec.name, i))]
        else:
            where = self.auth_args((spec.name, i))
        cmd = [sys.executable, "-m", spec.module, str(self.config),
               "--config-sha256", config_digest(self.config_bytes, self.opts.overrides),
               *(a for o in self.opts.overrides for a in ("--set", o.text)),
               "--connect", self.endpoint, "--run-id", self.run_id, "--id", str(i), *where,
               "--parent-pid", str(os.getpid()), "--death-signal", spec.death_signal.name,
               *spec.extra, *extra]
        if self.opts.zenoh_config_file:
            cmd += ["--zenoh-config", self.opts.zenoh_config_file]
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True,
                                pass_fds=() if self.lock_fd is None else (self.lock_fd,))
        self.children.append(_Child(spec, i, name, proc, log, extra, restarts))

    def start(self) -> None:
        """This host's members in registry order; the clock gets the run's members to await."""
        others: list[Member] = [(s.name, i) for s, i in self.plan if not s.clock]
        if self.clock_routes:
            others.append(LAUNCHER)  # it joins only once the clock's router is up
        for spec, i in self.local:
            keeps = spec.recorder or (spec.clock and self.clock_keeps_run)
            extra = ["--trajectory", str(self.traj_path)] if keeps else []
            if spec.recorder:
                extra += ["--output", str(self.log_path)]
            if spec.live:
                extra += ["--port", str(self.opts.live)]
            if spec.clock:
                # Agents are awaited by the clock from the config; the rest are told.
                extra += ["--await", format_members(m for m in others if m[0] != "agent"),
                          "--startup-timeout", str(self.opts.startup_timeout)]
            self._spawn(spec, i, [str(a) for a in extra])

    def auth_args(self, member: Member) -> list[str]:
        """How a member proves it belongs to the run: its certificates, or its password."""
        if self.opts.insecure:
            return []
        if self.opts.certs_dir is not None:
            return ["--certs", str(self.opts.certs_dir)]
        return ["--credentials", str(credentials_file(self.secrets, member))]

    def launcher_auth(self) -> dict[str, Any]:
        """This launcher's own session (a client of a router it does not host)."""
        if self.opts.insecure:
            return {}
        if self.opts.certs_dir is not None:
            return tls_client(self.opts.certs_dir, LAUNCHER)
        return client_auth(read_credentials(credentials_file(self.secrets, LAUNCHER)))

    @property
    def own_secrets(self) -> bool:
        """This launcher made the run's secrets (and removes them after the run)."""
        return (self.opts.secrets_dir is None and self.opts.certs_dir is None
                and not self.opts.insecure)

    @property
    def records(self) -> bool:
        """This host runs the recorder: the run is read back from its log."""
        return any(spec.recorder for spec, _ in self.local)

    @property
    def clock_keeps_run(self) -> bool:
        """Nothing records: the clock keeps the run and saves its trajectory."""
        return not any(s.recorder for s, _ in self.plan)

    @property
    def log_path(self) -> Path:
        return self.out / "log.mcap"

    @property
    def traj_path(self) -> Path:
        return self.out / "trajectory.npz"

    def expected_tokens(self) -> set[str]:
        return {self.keys.alive(spec.name, i) for spec, i in self.plan}

    def check_children(self) -> None:
        """Report every role that has ended, once (the clock's or a role's normal end); a
        failed one is restarted where ``[launch]`` says so, after its backoff."""
        policy = self.cfg.launch
        for c in self.children:
            code = c.proc.poll()
            if code is not None and not c.reported:
                c.reported = True
                if code == 0 and (c.spec.clock or c.spec.exits_at_end):
                    continue
                why = _last_error(Path(c.log.name)) if code > 0 else None
                msg = f"{c.label} {_describe_exit(code)}" + (f": {why}" if why else "")
                if (self.restarting and c.spec.restartable and policy.restart is Restart.ON_FAILURE
                        and c.restarts < policy.max_restarts):
                    self.restarts.append((time.monotonic() + policy.backoff, c))
                    tqdm.write(f"warning: {msg}; restarting it ({c.restarts + 1} of "
                               f"{policy.max_restarts}) in {policy.backoff:g} s",
                               file=sys.stderr)
                    continue
                self.failures.append(msg)
                tqdm.write(f"error: {msg} (its output: {self.out / 'roles'})", file=sys.stderr)
                for line in c.errors():  # what it said went wrong, e.g. a robot without pose
                    tqdm.write(f"  {line}", file=sys.stderr)

    def inject(self, now: float, report: Callable[[str, float], None]) -> None:
        """The process faults due at sim time ``now`` on this host's members: SIGKILL, or
        SIGSTOP until the fault's end and then SIGCONT; each reported as it happens."""
        for k, f in list(self.process_faults):
            child = next((c for c in self.children if (c.spec.name, c.id) == f.member()), None)
            if now < f.at or child is None:
                continue
            self.process_faults.remove((k, f))
            with contextlib.suppress(ProcessLookupError):
                if f.kind is FaultKind.KILL:
                    os.kill(child.proc.pid, signal.SIGKILL)
                    report(f"fault {k} kill: {f.target} (pid {child.proc.pid}), t = {f.at:g} s",
                           now)
                else:
                    os.kill(child.proc.pid, signal.SIGSTOP)
                    self.paused.append((k, f, child))
                    report(f"fault {k} pause starts: {f.target} (pid {child.proc.pid}), "
                           f"t = {f.at:g} to {f.until:g} s", now)
        for k, f, child in list(self.paused):
            if now >= f.until:
                self.paused.remove((k, f, child))
                with contextlib.suppress(ProcessLookupError):
                    os.kill(child.proc.pid, signal.SIGCONT)
                report(f"fault {k} pause ends: {f.target}", now)

    def restart_due(self) -> None:
        """Start again the failed roles whose backoff is over."""
        now = time.monotonic()
        for due, c in [r for r in self.restarts if r[0] <= now]:
            self.restarts.remove((due, c))
            c.log.close()
            self.children.remove(c)
            self._spawn(c.spec, c.id, c.extra, c.restarts + 1)

    def clock(self) -> _Child | None:
        return next((c for c in self.children if c.spec.clock), None)

    def vital_failure(self) -> _Child | None:
        return next((c for c in self.children
                     if c.spec.vital and c.proc.poll() not in (None, 0)), None)

    def vital_gone(self, obs: _Observer) -> str | None:
        """A vital member on another host (one that does not end by itself) whose token went
        before the run's final clock: its launcher stops only its own host's part of the run.
        Asked during the run and once after it, since a clock left with no robot to wait for
        can finish the run before the next look."""
        with obs.lock:
            return next((self._name(s, i) for s, i in self.plan
                         if s.vital and not s.exits_at_end and (s, i) not in self.local
                         and self.keys.alive(s.name, i) in obs.left), None)

    def recorder(self) -> _Child | None:
        return next((c for c in self.children if c.spec.recorder), None)

    def stop(self) -> None:
        """SIGINT, then SIGTERM, then SIGKILL, to each process group, with timeouts."""
        for _, _, c in self.paused:  # a stopped process would not see the first two
            with contextlib.suppress(ProcessLookupError):
                os.kill(c.proc.pid, signal.SIGCONT)
        stop_escalating([c.proc for c in self.children], groups=True)
        for c in self.children:
            c.reported = c.reported or c.proc.poll() is not None
            c.log.close()


def _wait_live(launch: _Launch, router: Link, obs: _Observer, timeout: float) -> bool:
    """Every planned token live; False (with the reason in failures) if a role ends first."""

    def a_role_failed() -> bool:
        launch.check_children()
        return bool(launch.failures)

    want = launch.expected_tokens()
    if router.await_tokens(launch.keys.alive_all(), want.issubset, timeout, a_role_failed):
        return True
    if launch.failures:
        return False
    with obs.lock:
        missing = sorted(f"{key.role} {key.id}" for k in want - obs.alive
                         if (key := launch.keys.parse(k)) is not None)
    launch.failures.append(f"not live within {timeout:g} s: {', '.join(missing)}")
    return False


def _run(launch: _Launch, obs: _Observer, progress: bool, link: Link) -> None:
    """Until the clock ends (here, or its final clock from another host). A vital role that
    fails (the recorder on a full disk, say) ends the run: a run whose log is lost is not
    worth going on with."""
    launch.restarting = True
    clock = launch.clock()
    steps = launch.cfg.steps
    dt = launch.cfg.run.dt
    events = link.publisher(launch.keys.event("launcher", 0), block=False)

    def report(detail: str, now: float) -> None:
        events.put(encode(Event(role="launcher", id=0, tick=round(now / dt), t=now,
                                kind=EventKind.FAULT, detail=detail)))

    def going() -> bool:
        return clock.proc.poll() is None if clock is not None else not obs.final.is_set()

    with tqdm(total=steps, desc="swarm up", unit="tick", disable=not progress,
              leave=False) as bar:
        gone: str | None = None
        while going():
            obs.final.wait(0.2)
            bar.update(max(0, min(obs.tick, steps) - bar.n))
            launch.inject(max(obs.tick, 0) * dt, report)
            launch.check_children()
            launch.restart_due()
            failed = launch.vital_failure()
            if failed is not None:
                launch.failures.append(
                    f"the {failed.name} failed: run stopped"
                    + (", the log is readable up to its last flushed chunk"
                       if failed.spec.recorder else ""))
                break
            if (gone := launch.vital_gone(obs)) is not None:
                break
        else:
            gone = launch.vital_gone(obs)
        if gone is not None:
            launch.failures.append(f"the {gone} left the run (its host's launcher reports "
                                   "why): run stopped")
    launch.restarting = False
    launch.check_children()


def _report_timing(log_path: Path, cfg: Config) -> None:
    """A realtime run's control timing, from the recorder's ``swarm.timing``, and a warning
    when more commands than ``[realtime] late_warning`` came later than one period."""
    timing = read_metadata(log_path, "swarm.timing")
    if not timing:
        return
    for line in format_timing(timing):
        print(line)
    if (warning := late_warning(timing, cfg.realtime.late_warning)) is not None:
        print(warning, file=sys.stderr)


def _trajectory(launch: _Launch, last: int) -> tuple[Trajectory, int, str, bool]:
    """The run as its log holds it — saved by the recorder once it finished the log, or else
    read back from the log (as `swarm log info` does) — or, when nothing records, as the
    clock kept it; with the number of robot-state samples missing, the source, and whether
    it is still to be saved (read back here: no role saved it; a saved one is never saved
    again, so a full disk after the run cannot fail it)."""
    keeper = launch.recorder() or (launch.clock() if launch.clock_keeps_run else None)
    unsaved = False
    if keeper is not None and keeper.proc.returncode == 0 and launch.traj_path.is_file():
        source = "the log" if launch.records else f"what the {keeper.name} kept"
        traj = Trajectory.load(launch.traj_path)
    elif not launch.records:
        raise _NotHere
    else:
        from runlog.logfile import read_log
        from runlog.readback import trajectory_of
        from runlog.topics import trajectory_topic

        source, unsaved = "the log", True
        traj = trajectory_of(read_log(launch.log_path, keep=trajectory_topic), launch.cfg)
    return traj, (last + 1 - len(traj.t)) * len(launch.cfg.robots), source, unsaved


def _driven(detail: str) -> str:
    """A ``driven`` event's detail, short: ``driven 5.20 s of 12 s; gone since …`` ->
    ``5.20 s (gone since …)``."""
    head, _, rest = detail.partition("; ")
    short = head.removeprefix("driven ").split(" of ")[0]
    return short + (f" ({rest})" if rest else "")


class _NotHere(Exception):
    """The run's trajectory is summarised on another host (the recorder's)."""


class LaunchError(Exception):
    """The run cannot start (its output directory, say); the message says why."""


def up(cfg: Config, opts: UpOptions, roles: Sequence[RoleSpec] = ROLES, *,
       run_dir: RunDir | None = None) -> int:
    """Run the distributed system for the config with these roles; the exit code. The run
    holds its directory (``run_dir``, or one made here) until its last process ends."""
    launch = _Launch(cfg, opts, roles)
    run_dir = run_dir or RunDir(launch.out)
    try:
        launch.out.mkdir(parents=True, exist_ok=True)
        launch.lock_fd = run_dir.take(f"run {launch.run_id} (swarm up {opts.config_path}, "
                                      f"launcher pid {os.getpid()})")
    except RunDirHeld as held:
        raise LaunchError(f"--out {launch.out}: in use by {held}; wait for it to end or give "
                          "another --out") from None
    except OSError as err:
        raise LaunchError(f"--out {launch.out}: cannot write ({err.strerror})") from None
    try:
        return _up_held(launch, cfg, opts)
    finally:
        run_dir.release()


def _up_held(launch: _Launch, cfg: Config, opts: UpOptions) -> int:
    """:func:`up` once the run holds its directory."""
    try:
        (launch.out / "roles").mkdir(exist_ok=True)
        _write_read_only(launch.config, launch.config_bytes)
        launch.traj_path.unlink(missing_ok=True)  # a previous run's, in --out
        tempfile.TemporaryFile(dir=launch.out).close()
    except OSError as err:
        raise LaunchError(f"--out {launch.out}: cannot write ({err.strerror})") from None
    try:
        if launch.own_secrets:
            shutil.rmtree(launch.secrets, ignore_errors=True)  # a previous run's, in --out
            write_secrets(launch.plan, launch.secrets)
        if opts.connect is None:
            settings = _ROUTER_ADMIN | ({} if opts.insecure else router_overrides(
                cfg, launch.run_id, launch.plan, secrets=launch.secrets, certs=opts.certs_dir))
            if launch.clock_routes:
                launch.router_file.unlink(missing_ok=True)  # a previous run's, in --out
                write_private(launch.router_file, json.dumps(settings, indent=1))
                return _up(launch, None)
            link = Link.open(mode="router", endpoint=launch.endpoint,
                             overrides=settings | cfg.zenoh, config_file=opts.zenoh_config_file)
        else:
            link = Link.open(mode="client", endpoint=launch.endpoint,
                             overrides=launch.launcher_auth() | cfg.zenoh,
                             config_file=opts.zenoh_config_file)
        with link:
            return _up(launch, link)
    except AccessError as err:
        raise LaunchError(str(err)) from None
    finally:
        if launch.own_secrets:
            shutil.rmtree(launch.secrets, ignore_errors=True)


def _write_read_only(path: Path, data: bytes) -> None:
    """``path`` replaced whole by ``data``, read-only (mode 0444)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o444)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _join_clock_router(launch: _Launch) -> Link:
    """This launcher's session on the router its clock opens, tried until the clock listens;
    LaunchError if a role fails first or the startup timeout passes."""
    opts = launch.opts
    overrides = launch.launcher_auth() | connect_retry(0.5) | launch.cfg.zenoh
    deadline = time.monotonic() + opts.startup_timeout
    while True:
        try:
            return Link.open(mode="client", endpoint=launch.endpoint, overrides=overrides,
                             config_file=opts.zenoh_config_file)
        except SessionError as err:
            launch.check_children()
            if launch.failures or time.monotonic() > deadline:
                why = "; ".join(launch.failures) or str(err)
                raise LaunchError(f"the run's router (its clock) is not reachable on "
                                  f"{launch.endpoint}: {why}") from None


def _up(launch: _Launch, link: Link | None) -> int:
    """Run with this launcher's session ``link``; None: the clock opens the router, joined
    once the roles are started."""
    cfg, opts = launch.cfg, launch.opts
    progress = sys.stderr.isatty() if opts.progress is None else opts.progress

    def on_term(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, on_term)
    interrupted = False
    stack = contextlib.ExitStack()
    try:
        if link is None:
            launch.start()
            link = stack.enter_context(_join_clock_router(launch))
            obs = _Observer(cfg, link, launch.keys)
            obs.announce(link)
        else:
            obs = _Observer(cfg, link, launch.keys)
            launch.start()
        where = "connected to" if opts.connect else "on"
        clock = launch.clock()
        router = f", the {clock.name}'s router" if launch.clock_routes and clock else ""
        print(f"run {launch.run_id}: {len(launch.children)} processes {where} {launch.endpoint} "
              f"({cfg.run.mode.value}{router}); output in {launch.out}", flush=True)
        if _wait_live(launch, link, obs, opts.startup_timeout):
            print(f"all {len(launch.expected_tokens())} roles live", flush=True)
            if opts.live is not None:
                print("live view: " + (f"ws://127.0.0.1:{opts.live}" if opts.live else
                                       f"its port is in {launch.out / 'roles' / 'live.log'}")
                      + " (Foxglove Studio: Open connection > Foxglove WebSocket)", flush=True)
            _run(launch, obs, progress, link)
        recorder = launch.recorder()
        if recorder is not None and obs.final.is_set():
            # It finishes its file by itself once it has recorded the world's final clock.
            with contextlib.suppress(subprocess.TimeoutExpired):
                recorder.proc.wait(timeout=_RECORDER_FINISH_TIMEOUT)
    except KeyboardInterrupt:
        interrupted = True
        print("interrupted: stopping every role", file=sys.stderr)
    finally:
        launch.stop()
        stack.close()
        signal.signal(signal.SIGTERM, previous)
    launch.check_children()
    last = max(0, min(obs.tick, cfg.steps))
    traj_path = launch.traj_path
    try:
        traj, missing, source, unsaved = _trajectory(launch, last)
    except _NotHere:
        pass  # the host with the recorder prints the summary
    except LogError as err:
        if obs.tick >= 0:  # a run stopped before its first tick has nothing to read back
            launch.failures.append(f"cannot read the run back: {err}")
    else:
        try:
            if unsaved:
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
    if driven := sorted((e.peer, e.detail) for e in obs.events if e.kind is EventKind.DRIVEN):
        # a ROS 2 run: which robots the world drove, for how long, and which it never did
        print("driven: " + ", ".join(f"robot {i} {_driven(d)}" for i, d in driven))
    if cfg.run.mode is Mode.LOCKSTEP and last < cfg.steps:
        print(f"run ended at tick {last} of {cfg.steps}")
    if launch.records and cfg.run.mode is Mode.REALTIME:
        _report_timing(launch.log_path, cfg)
    if launch.records:
        print(f"log: {launch.log_path}")
    if traj_path.exists():
        print(f"trajectories: {traj_path}")
    if interrupted:
        return 130
    for f in launch.failures:
        print(f"error: {f}", file=sys.stderr)
    return 1 if launch.failures or last < cfg.steps else 0
