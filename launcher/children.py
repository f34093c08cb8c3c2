"""``swarm up``'s children: each role's process and its lifecycle (spawn, watch, restart, stop).

Every child runs in its own process group with its output in ``<out>/roles/<name>.log``;
each exit is judged once by its spec (a clock's or an ``exits_at_end`` role's 0 is its normal
end), a failed restartable role is started again after ``[launch]``'s backoff, and stopping
escalates SIGINT → SIGTERM → SIGKILL per process group (:func:`bus.process.stop_escalating`).
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from tqdm import tqdm

from bus.process import stop_escalating
from swarm.config.model import Restart
from swarm.wire.keys import Member

from .plan import RunPlan
from .registry import RoleSpec

__all__ = ["Child", "Children", "error_lines"]

_ERROR_LINE = re.compile(r"^(error: |[\w.]*(Error|Exception)\b)")
_TAIL = 8192
"""Bytes read from the end of a role's log to find its error lines."""


def error_lines(log: Path, at_most: int = 5) -> list[str]:
    """A role's own account of why it ended: the last ``error:`` lines and exception lines of
    its log (at most ``at_most``, oldest first), or none if it wrote none."""
    try:
        with log.open("rb") as f:
            f.seek(max(0, f.seek(0, os.SEEK_END) - _TAIL))
            lines = f.read().decode("utf-8", "replace").splitlines()
    except OSError:
        return []
    return [s for ln in lines if _ERROR_LINE.match(s := ln.strip())][-at_most:]


def _describe_exit(code: int) -> str:
    if code < 0:
        return f"was killed by {signal.Signals(-code).name}"
    return f"exited with code {code}"


@dataclass
class Child:
    """One started role instance: its spec and id, its process, its log."""

    spec: RoleSpec
    id: int
    name: str
    """"world", "agent 3": the spec's name, with the id where the role has several."""
    proc: subprocess.Popen[bytes]
    log: IO[bytes]
    restarts: int = 0
    reported: bool = False

    @property
    def label(self) -> str:
        """Its name and pid, as reports name it."""
        return f"{self.name} (pid {self.proc.pid})"

    @property
    def member(self) -> Member:
        """(role name, id), as in its liveliness token."""
        return self.spec.name, self.id


class Children:
    """This host's role processes, the failures seen so far, the restarts due."""

    def __init__(self, plan: RunPlan) -> None:
        self.plan = plan
        self.all: list[Child] = []
        self.failures: list[str] = []
        """One line per failure of the run, printed as ``error:`` lines at its end."""
        self.restarts: list[tuple[float, Child]] = []
        """Failed roles to start again: (when, the failed child)."""
        self.restarting = False
        """Restarts apply once every role was live, until the run is being stopped."""
        self.lock_fd: int | None = None
        """The run directory's lock (:mod:`launcher.rundir`), inherited by every role."""

    def start(self) -> None:
        """This host's members in registry order (the clock last)."""
        for spec, i in self.plan.local:
            self._spawn(spec, i)

    def _spawn(self, spec: RoleSpec, i: int, restarts: int = 0) -> None:
        name = self.plan.name(spec, i)
        log = open(self.plan.out / "roles" / f"{name.replace(' ', '-')}.log",  # noqa: SIM115
                   "ab" if restarts else "wb")
        proc = subprocess.Popen(self.plan.command(spec, i), stdout=log,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                start_new_session=True,
                                pass_fds=() if self.lock_fd is None else (self.lock_fd,))
        self.all.append(Child(spec, i, name, proc, log, restarts))

    def check(self) -> None:
        """Report every role that has ended, once (the clock's or a role's normal end); a
        failed one is restarted where ``[launch]`` says so, after its backoff."""
        policy = self.plan.cfg.launch
        for c in self.all:
            code = c.proc.poll()
            if code is None or c.reported:
                continue
            c.reported = True
            if code == 0 and (c.spec.clock or c.spec.exits_at_end):
                continue
            said = error_lines(Path(c.log.name))
            why = said[-1].removeprefix("error: ") if said and code > 0 else None
            msg = f"{c.label} {_describe_exit(code)}" + (f": {why}" if why else "")
            if (self.restarting and c.spec.restartable and policy.restart is Restart.ON_FAILURE
                    and c.restarts < policy.max_restarts):
                self.restarts.append((time.monotonic() + policy.backoff, c))
                tqdm.write(f"warning: {msg}; restarting it ({c.restarts + 1} of "
                           f"{policy.max_restarts}) in {policy.backoff:g} s", file=sys.stderr)
                continue
            self.failures.append(msg)
            tqdm.write(f"error: {msg} (its output: {self.plan.out / 'roles'})", file=sys.stderr)
            for line in said:  # what it said went wrong, e.g. a robot without pose
                tqdm.write(f"  {line}", file=sys.stderr)

    def restart_due(self) -> None:
        """Start again the failed roles whose backoff is over."""
        now = time.monotonic()
        for due, c in [r for r in self.restarts if r[0] <= now]:
            self.restarts.remove((due, c))
            c.log.close()
            self.all.remove(c)
            self._spawn(c.spec, c.id, c.restarts + 1)

    def of(self, member: Member | None) -> Child | None:
        """The child that is this member, if this host started it."""
        return next((c for c in self.all if c.member == member), None)

    def clock(self) -> Child | None:
        """The run's clock, if this host runs it."""
        return next((c for c in self.all if c.spec.clock), None)

    def recorder(self) -> Child | None:
        """The run's recorder, if this host runs it."""
        return next((c for c in self.all if c.spec.recorder), None)

    def vital_failure(self) -> Child | None:
        """A vital role of this host that has failed (its failure stops the run)."""
        return next((c for c in self.all
                     if c.spec.vital and c.proc.poll() not in (None, 0)), None)

    def stop(self) -> None:
        """SIGINT, then SIGTERM, then SIGKILL, to each process group, with timeouts."""
        stop_escalating([c.proc for c in self.all], groups=True)
        for c in self.all:
            c.reported = c.reported or c.proc.poll() is not None
            c.log.close()
