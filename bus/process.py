"""A role process's plumbing, and its launcher's: what needs neither a config nor Zenoh.

- :func:`die_with_parent`: the kernel's signal to the process when its launcher dies;
- :func:`stop_on_signals`: SIGINT and SIGTERM only set a stop flag, which the loop checks;
- :func:`stop_escalating`: how a launcher stops its children — SIGINT, then SIGTERM, then
  SIGKILL, with timeouts, as ``ros2 launch`` does.

The roles (through :mod:`bus.args` and :class:`bus.role.Role`), ``swarm up`` and the
benchmark, its bare-Zenoh baseline included, all use these; this module imports only the
standard library, so the baseline stays bare. The command line itself is
:class:`bus.cmdline.RoleArgs`.
"""

from __future__ import annotations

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

__all__ = ["RECORDER_FINISH", "STOP_STEPS", "die_with_parent", "stop_escalating",
           "stop_on_signals"]

_PR_SET_PDEATHSIG = 1

STOP_STEPS = ((signal.SIGINT, 5.0), (signal.SIGTERM, 3.0), (signal.SIGKILL, 2.0))
"""The stop escalation: each signal, then how long to wait for it (seconds)."""

RECORDER_FINISH = 30.0
"""Seconds the run's clock and its launcher give the recorder, after the final clock, to
finish its file before they stop waiting for it."""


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
