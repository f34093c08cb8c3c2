"""A role process's plumbing, and its launcher's: what needs neither a config nor Zenoh.

- :func:`add_role_arguments`: the one command line of a role process (``--connect``,
  ``--run-id``, ``--id``, the death signal its launcher asks for, and how its session
  reaches the run: ``--router``, ``--credentials``, ``--certs``, ...);
- :func:`die_with_parent`: the kernel's signal to the process when its launcher dies;
- :func:`stop_on_signals`: SIGINT and SIGTERM only set a stop flag, which the loop checks;
- :func:`stop_escalating`: how a launcher stops its children — SIGINT, then SIGTERM, then
  SIGKILL, with timeouts, as ``ros2 launch`` does.

The roles (through :mod:`bus.args` and :class:`bus.role.Role`), ``swarm up`` and the
benchmark, its bare-Zenoh baseline included, all use these; this module imports only the
standard library, so the baseline stays bare. The baseline takes the command line without
the session's options (``session=False``): it opens its own plain Zenoh session, with no
credentials, certificates or router settings.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from types import FrameType

__all__ = ["CONFIG_HELP", "RUN_ID_HELP", "STOP_STEPS", "add_role_arguments", "die_with_parent",
           "stop_escalating", "stop_on_signals"]

_PR_SET_PDEATHSIG = 1

STOP_STEPS = ((signal.SIGINT, 5.0), (signal.SIGTERM, 3.0), (signal.SIGKILL, 2.0))
"""The stop escalation: each signal, then how long to wait for it (seconds)."""


def _signal(name: str) -> signal.Signals:
    try:
        return signal.Signals[name if name.startswith("SIG") else f"SIG{name}"]
    except KeyError:
        raise argparse.ArgumentTypeError(f"unknown signal {name!r}") from None


CONFIG_HELP = "the run's TOML config (swarm check validates it)"
RUN_ID_HELP = "the run's id: its keys live under swarm/<run-id>/"


def add_role_arguments(p: argparse.ArgumentParser, *, first: str = "config",
                       first_help: str | None = None,
                       id_help: str = "this instance's id (0: a run has one)",
                       run_id_type: Callable[[str], str] = str,
                       death_signal: signal.Signals = signal.SIGKILL,
                       session: bool = False) -> None:
    """The arguments every role process takes: its input (``first``), where the run is, which
    instance it is, (hidden: the launcher's) whom to die with and by which signal, and with
    ``session`` how its session joins the run (what :class:`bus.role.RoleArgs` holds)."""
    p.add_argument(first, help=first_help)
    p.add_argument("--connect", required=True, metavar="ENDPOINT",
                   help="Zenoh endpoint of the run's router, e.g. tcp/127.0.0.1:7447")
    p.add_argument("--run-id", required=True, type=run_id_type, help=RUN_ID_HELP)
    p.add_argument("--id", type=int, default=0, help=id_help)
    p.add_argument("--parent-pid", type=int, help=argparse.SUPPRESS)
    p.add_argument("--death-signal", type=_signal, default=death_signal, help=argparse.SUPPRESS)
    if not session:
        return
    p.add_argument("--zenoh-config", metavar="FILE",
                   help="a Zenoh config file (json5), the config's [zenoh] table applied on top")
    p.add_argument("--certs", metavar="DIR",
                   help="the run's certificates (`swarm certs`): mutual TLS with the router")
    p.add_argument("--credentials", metavar="FILE",
                   help="this role's user/password for the run's router (a file only its "
                        "owner can read; `swarm up` makes one per role)")
    p.add_argument("--router", metavar="FILE",
                   help="be the run's router, listening on the --connect endpoint, with the "
                        "Zenoh settings in FILE (JSON; `swarm up` writes it)")
    p.add_argument("--connect-timeout", type=float, default=0.0, metavar="S",
                   help="keep trying to reach the router for S seconds (default: fail at once)")
    p.add_argument("--controller-dir", metavar="DIR", help=argparse.SUPPRESS)
    """The directory a ``[controller]`` file is relative to: the checked config's own (the
    launcher's roles read a copy of the config in the run directory)."""


def die_with_parent(parent_pid: int, sig: signal.Signals = signal.SIGKILL) -> None:
    """Ask the kernel for ``sig`` when the parent dies; if it already has, send it now.

    SIGKILL for the tick-path roles: once the router (the world's session) is gone, a lockstep
    put may block inside Zenoh for good, where no Python signal handler can run. The
    recorder, which only receives, asks for SIGTERM so that it still finishes its file.
    """
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, sig)
    if os.getppid() != parent_pid:
        os.kill(os.getpid(), sig)


def stop_on_signals(stop: threading.Event,
                    on_stop: Callable[[signal.Signals], None] | None = None) -> threading.Event:
    """SIGINT and SIGTERM set ``stop`` (and tell ``on_stop`` which signal it was); returns
    ``stop``. A loop that checks it ends cleanly where a KeyboardInterrupt could not."""

    def on_signal(signum: int, frame: FrameType | None) -> None:
        # A second signal would run this handler inside the first one, and block for good on
        # the lock Event.set holds: block both before touching it (stopping is for good;
        # SIGKILL still ends the process).
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
        if stop.is_set():
            return
        if on_stop is not None:
            on_stop(signal.Signals(signum))
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return stop


def stop_escalating(procs: Sequence[subprocess.Popen[bytes]], *, groups: bool = False) -> None:
    """Stop these processes (only these: by pid, or with ``groups`` each one's process group,
    for children started in a session of their own): each signal of :data:`STOP_STEPS` to
    those still running, then wait up to its timeout for them all."""
    todo = [p for p in procs if p.poll() is None]
    for sig, timeout in STOP_STEPS:
        if not todo:
            return
        for p in todo:
            with contextlib.suppress(ProcessLookupError):
                (os.killpg if groups else os.kill)(p.pid, sig)
        until = time.monotonic() + timeout
        for p in todo:
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.wait(timeout=max(0.0, until - time.monotonic()))
        todo = [p for p in todo if p.poll() is None]
