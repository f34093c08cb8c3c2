"""Starting the steering tests' stand-in processes (the router, the teleop node) and waiting
on the line each prints once it is up."""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def started(cmd: list[str], ready: str) -> subprocess.Popen[str]:
    """``cmd`` running (its stdin a pipe), once its first line begins with ``ready``."""
    proc = subprocess.Popen(cmd, cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    assert proc.stdout is not None
    line = proc.stdout.readline()  # blocks until the process says it is up (or dies)
    assert line.startswith(ready), line
    return proc
