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

The steps are here; the plan is :mod:`launcher.plan`, the processes :mod:`launcher.children`,
the kill and pause faults :mod:`launcher.faults`, the launcher's session
:mod:`launcher.observer`, the final report :mod:`launcher.report`.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from types import FrameType

from tqdm import tqdm

from bus.access import AccessError, write_private
from bus.link import Link
from bus.process import RECORDER_FINISH
from bus.session import SessionError, connect_retry
from swarm.config.model import Config
from swarm.wire.codec import encode
from swarm.wire.messages import Event, EventKind

from .children import Children
from .faults import ProcessFaults
from .observer import Observer
from .plan import LaunchError, RunPlan, UpOptions
from .registry import ROLES, RoleSpec
from .report import report
from .rundir import RunDir, RunDirHeld
from .secrets import OBSERVER, router_overrides, write_secrets

__all__ = ["OBSERVER", "LaunchError", "UpOptions", "up"]

# The router's admin space lets an observer see who subscribes to what (Zenoh's own view).
_ROUTER_ADMIN = {"adminspace/enabled": True, "adminspace/permissions/read": True}


def up(cfg: Config, opts: UpOptions, roles: Sequence[RoleSpec] = ROLES, *,
       run_dir: RunDir | None = None) -> int:
    """Run the distributed system for the config with these roles; the exit code. The run
    holds its directory (``run_dir``, or one made here) until its last process ends."""
    plan = RunPlan(cfg, opts, roles)
    children = Children(plan)
    run_dir = run_dir or RunDir(plan.out)
    try:
        plan.out.mkdir(parents=True, exist_ok=True)
        children.lock_fd = run_dir.take(f"run {plan.run_id} (swarm up {opts.config_path}, "
                                        f"launcher pid {os.getpid()})")
    except RunDirHeld as held:
        raise LaunchError(f"--out {plan.out}: in use by {held}; wait for it to end or give "
                          "another --out") from None
    except OSError as err:
        raise LaunchError(f"--out {plan.out}: cannot write ({err.strerror})") from None
    try:
        return _up_held(plan, children)
    finally:
        run_dir.release()


def _up_held(plan: RunPlan, children: Children) -> int:
    """:func:`up` once the run holds its directory."""
    cfg, opts = plan.cfg, plan.opts
    try:
        (plan.out / "roles").mkdir(exist_ok=True)
        _write_read_only(plan.config, plan.config_bytes)
        plan.traj_path.unlink(missing_ok=True)  # a previous run's, in --out
        tempfile.TemporaryFile(dir=plan.out).close()
    except OSError as err:
        raise LaunchError(f"--out {plan.out}: cannot write ({err.strerror})") from None
    try:
        if plan.own_secrets:
            shutil.rmtree(plan.secrets, ignore_errors=True)  # a previous run's, in --out
            write_secrets(plan.plan, plan.secrets)
        if opts.connect is None:
            settings = _ROUTER_ADMIN | ({} if opts.insecure else router_overrides(
                cfg, plan.run_id, plan.plan, secrets=plan.secrets, certs=opts.certs_dir))
            if plan.clock_routes:
                plan.router_file.unlink(missing_ok=True)  # a previous run's, in --out
                write_private(plan.router_file, json.dumps(settings, indent=1))
                return _up(plan, children, None)
            link = Link.open(mode="router", endpoint=plan.endpoint,
                             overrides=settings | cfg.zenoh, config_file=opts.zenoh_config_file)
        else:
            link = Link.open(mode="client", endpoint=plan.endpoint,
                             overrides=plan.launcher_auth() | cfg.zenoh,
                             config_file=opts.zenoh_config_file)
        with link:
            return _up(plan, children, link)
    except AccessError as err:
        raise LaunchError(str(err)) from None
    finally:
        if plan.own_secrets:
            shutil.rmtree(plan.secrets, ignore_errors=True)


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


def _join_clock_router(plan: RunPlan, children: Children) -> Link:
    """This launcher's session on the router its clock opens, tried until the clock listens;
    LaunchError if a role fails first or the startup timeout passes."""
    opts = plan.opts
    overrides = plan.launcher_auth() | connect_retry(0.5) | plan.cfg.zenoh
    deadline = time.monotonic() + opts.startup_timeout
    while True:
        try:
            return Link.open(mode="client", endpoint=plan.endpoint, overrides=overrides,
                             config_file=opts.zenoh_config_file)
        except SessionError as err:
            children.check()
            if children.failures or time.monotonic() > deadline:
                why = "; ".join(children.failures) or str(err)
                raise LaunchError(f"the run's router (its clock) is not reachable on "
                                  f"{plan.endpoint}: {why}") from None


def _wait_live(plan: RunPlan, children: Children, router: Link, obs: Observer,
               timeout: float) -> bool:
    """Every planned token live; False (with the reason in failures) if a role ends first."""

    def a_role_failed() -> bool:
        children.check()
        return bool(children.failures)

    want = plan.expected_tokens()
    if router.await_tokens(plan.keys.alive_all(), want.issubset, timeout, a_role_failed):
        return True
    if children.failures:
        return False
    with obs.lock:
        missing = sorted(f"{key.role} {key.id}" for k in want - obs.alive
                         if (key := plan.keys.parse(k)) is not None)
    children.failures.append(f"not live within {timeout:g} s: {', '.join(missing)}")
    return False


def _vital_gone(plan: RunPlan, obs: Observer) -> str | None:
    """A vital member on another host (one that does not end by itself) whose token went
    before the run's final clock: its launcher stops only its own host's part of the run.
    Asked during the run and once after it, since a clock left with no robot to wait for
    can finish the run before the next look."""
    with obs.lock:
        return next((plan.name(s, i) for s, i in plan.plan
                     if s.vital and not s.exits_at_end and (s, i) not in plan.local
                     and plan.keys.alive(s.name, i) in obs.left), None)


def _run(plan: RunPlan, children: Children, faults: ProcessFaults, obs: Observer,
         progress: bool, link: Link) -> None:
    """Until the clock ends (here, or its final clock from another host). A vital role that
    fails (the recorder on a full disk, say) ends the run: a run whose log is lost is not
    worth going on with."""
    children.restarting = True
    clock = children.clock()
    steps = plan.cfg.steps
    dt = plan.cfg.run.dt
    events = link.publisher(plan.keys.event("launcher", 0), block=False)

    def report_fault(detail: str, now: float) -> None:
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
            faults.inject(max(obs.tick, 0) * dt, children, report_fault)
            children.check()
            children.restart_due()
            failed = children.vital_failure()
            if failed is not None:
                children.failures.append(
                    f"the {failed.name} failed: run stopped"
                    + (", the log is readable up to its last flushed chunk"
                       if failed.spec.recorder else ""))
                break
            if (gone := _vital_gone(plan, obs)) is not None:
                break
        else:
            gone = _vital_gone(plan, obs)
        if gone is not None:
            children.failures.append(f"the {gone} left the run (its host's launcher reports "
                                     "why): run stopped")
    children.restarting = False
    children.check()


def _up(plan: RunPlan, children: Children, link: Link | None) -> int:
    """Run with this launcher's session ``link``; None: the clock opens the router, joined
    once the roles are started."""
    cfg, opts = plan.cfg, plan.opts
    progress = sys.stderr.isatty() if opts.progress is None else opts.progress
    faults = ProcessFaults(cfg)

    def on_term(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, on_term)
    interrupted = False
    stack = contextlib.ExitStack()
    try:
        if link is None:
            children.start()
            link = stack.enter_context(_join_clock_router(plan, children))
            obs = Observer(link, plan.keys)
            obs.announce(link)
        else:
            obs = Observer(link, plan.keys)
            children.start()
        where = "connected to" if opts.connect else "on"
        clock = children.clock()
        router = f", the {clock.name}'s router" if plan.clock_routes and clock else ""
        print(f"run {plan.run_id}: {len(children.all)} processes {where} {plan.endpoint} "
              f"({cfg.run.mode.value}{router}); output in {plan.out}", flush=True)
        if _wait_live(plan, children, link, obs, opts.startup_timeout):
            print(f"all {len(plan.expected_tokens())} roles live", flush=True)
            if opts.live is not None:
                print("live view: " + (f"ws://127.0.0.1:{opts.live}" if opts.live else
                                       f"its port is in {plan.out / 'roles' / 'live.log'}")
                      + " (Foxglove Studio: Open connection > Foxglove WebSocket)", flush=True)
            _run(plan, children, faults, obs, progress, link)
        recorder = children.recorder()
        if recorder is not None and obs.final.is_set():
            # It finishes its file by itself once it has recorded the world's final clock.
            with contextlib.suppress(subprocess.TimeoutExpired):
                recorder.proc.wait(timeout=RECORDER_FINISH)
    except KeyboardInterrupt:
        interrupted = True
        print("interrupted: stopping every role", file=sys.stderr)
    finally:
        faults.resume_all()
        children.stop()
        stack.close()
        signal.signal(signal.SIGTERM, previous)
    children.check()
    return report(plan, children, obs, interrupted)
