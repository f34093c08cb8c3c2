"""The process faults of ``[[faults]]`` (kill, pause) that ``swarm up`` injects in its roles.

The network faults (drop, delay, partition) are the seam's (:mod:`bus.faults`); these act on
a role's process: SIGKILL at the fault's time, or SIGSTOP from its start to its end and then
SIGCONT. Each is reported, as it happens, as one of the launcher's ``fault`` events.
"""

from __future__ import annotations

import contextlib
import os
import signal
from collections.abc import Callable

from swarm.config.model import Config, FaultConfig, FaultKind

from .children import Child, Children

__all__ = ["ProcessFaults"]


class ProcessFaults:
    """The config's kill and pause faults on this host's members, until they are done."""

    def __init__(self, cfg: Config) -> None:
        self.due = [(k, f) for k, f in enumerate(cfg.faults)
                    if f.kind in (FaultKind.KILL, FaultKind.PAUSE)]
        """(index in ``[[faults]]``, fault) not yet injected."""
        self.paused: list[tuple[int, FaultConfig, Child]] = []

    def inject(self, now: float, children: Children,
               report: Callable[[str, float], None]) -> None:
        """The faults due at sim time ``now`` on this host's members, and the pauses that end
        by then; ``report(detail, now)`` for each."""
        for k, f in list(self.due):
            child = children.of(f.member())
            if now < f.at or child is None:
                continue
            self.due.remove((k, f))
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

    def resume_all(self) -> None:
        """SIGCONT to every paused role: a stopped process would not see SIGINT or SIGTERM."""
        for _, _, c in self.paused:
            with contextlib.suppress(ProcessLookupError):
                os.kill(c.proc.pid, signal.SIGCONT)
