"""A run's output directory, held by one run at a time.

``swarm up`` takes an exclusive ``flock`` on ``<out>/lock`` before it writes anything there,
and every role it starts inherits that open file (``pass_fds``). The lock belongs to the open
file description, so it lasts until the last process of the run has exited — the recorder
finishing its log after its launcher was killed included — and the kernel releases it
however they end. A second ``swarm up`` on the directory, with or without ``--overwrite``,
finds the lock held and is refused with the holder's own line (its run id, config, pid),
having changed nothing. The file is never removed: a second run could then lock a new file
while the first still holds the old one.
"""

from __future__ import annotations

import errno
import fcntl
import os
import time
from pathlib import Path

__all__ = ["LOCK_NAME", "RunDir", "RunDirHeld"]

LOCK_NAME = "lock"


class RunDirHeld(Exception):
    """The directory is held by a running run; the message is the holder's line."""


class RunDir:
    """The lock on one run directory, taken in two steps: :meth:`take_existing` before the
    directory's contents are judged (a held directory is refused before anything else), and
    :meth:`take` once the run goes ahead (the directory exists by then)."""

    def __init__(self, out: Path) -> None:
        self.out = out
        self.fd: int | None = None

    @property
    def path(self) -> Path:
        """The lock file, ``<out>/lock``."""
        return self.out / LOCK_NAME

    def _lock(self, fd: int) -> None:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            if err.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
                os.close(fd)
                raise
            who = os.pread(fd, 4096, 0).decode("utf-8", "replace").strip()
            os.close(fd)
            raise RunDirHeld(who or "a running run") from None
        self.fd = fd

    def take_existing(self) -> None:
        """Lock the directory's lock file if it has one (creating nothing)."""
        if self.fd is None and self.path.is_file():
            self._lock(os.open(self.path, os.O_RDWR | os.O_CLOEXEC))

    def take(self, who: str) -> int:
        """Lock the directory for this run and write ``who`` into the lock file; the file
        descriptor every role is to inherit."""
        if self.fd is None:
            self._lock(os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644))
        assert self.fd is not None
        line = f"{who}, since {time.strftime('%Y-%m-%d %H:%M:%S')}\n".encode()
        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, line, 0)
        return self.fd

    def release(self) -> None:
        """This process's hold ends (the roles' copies end with them)."""
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
