"""What every role process shares: its config, keys, Zenoh session, stop signal, token.

A role stops cleanly on SIGINT or SIGTERM (``Role.stopping`` is set; loops check it), and
on Linux is killed when the process that started it dies (``PR_SET_PDEATHSIG``), so no role
outlives a killed launcher.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
from dataclasses import dataclass, field
from types import FrameType

import zenoh

from swarm.config import Config, Mode
from swarm.keys import Keys
from swarm.messages import Event, EventKind

from .session import open_session, zenoh_config

__all__ = ["Role", "RoleArgs", "die_with_parent"]

_PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int, sig: signal.Signals = signal.SIGKILL) -> None:
    """Ask the kernel for ``sig`` when the parent dies; if it already has, send it now.

    SIGKILL for the tick-path roles: once the router (in the launcher) is gone, a lockstep
    put may block inside Zenoh for good, where no Python signal handler can run. The
    recorder, which only receives, asks for SIGTERM so that it still finishes its file.
    """
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, sig)
    if os.getppid() != parent_pid:
        os.kill(os.getpid(), sig)


@dataclass(frozen=True)
class RoleArgs:
    endpoint: str
    run_id: str
    zenoh_config_file: str | None = None
    parent_pid: int | None = None


@dataclass
class Role:
    """An opened role: call :meth:`close` (or use ``with``) when done."""

    name: str
    id: int
    cfg: Config
    keys: Keys
    session: zenoh.Session
    _events: zenoh.Publisher
    stopping: threading.Event = field(default_factory=threading.Event)
    _token: zenoh.LivelinessToken | None = None

    @classmethod
    def open(cls, name: str, rid: int, cfg: Config, args: RoleArgs) -> Role:
        if args.parent_pid is not None:
            die_with_parent(args.parent_pid)
        conf = zenoh_config(mode="client", endpoint=args.endpoint, overrides=cfg.zenoh,
                            config_file=args.zenoh_config_file)
        keys = Keys(args.run_id)
        session = open_session(conf)
        role = cls(name, rid, cfg, keys, session, session.declare_publisher(keys.event(name, rid)))

        def on_signal(signum: int, frame: FrameType | None) -> None:
            role.stopping.set()

        signal.signal(signal.SIGINT, on_signal)
        signal.signal(signal.SIGTERM, on_signal)
        return role

    def announce(self) -> None:
        """Declare the liveliness token: call once everything this role listens to is declared."""
        self._token = self.session.liveliness().declare_token(self.keys.alive(self.name, self.id))

    def publisher(self, key: str) -> zenoh.Publisher:
        """A publisher on the tick path: lockstep blocks rather than drop a sample (a drop
        would be a missed deadline); realtime drops, since only the latest value matters."""
        cc = (zenoh.CongestionControl.BLOCK if self.cfg.run.mode is Mode.LOCKSTEP
              else zenoh.CongestionControl.DROP)
        return self.session.declare_publisher(key, congestion_control=cc)

    def event(self, kind: EventKind, tick: int, t: float, peer: int | None = None,
              detail: str = "") -> None:
        self._events.put(Event(role=self.name, id=self.id, tick=tick, t=t, kind=kind,
                               peer=peer, detail=detail).encode())

    def close(self) -> None:
        if self._token is not None:
            self._token.undeclare()
        self.session.close()

    def __enter__(self) -> Role:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
