"""The tick path's CPU scheduling in realtime mode: ``SCHED_FIFO`` where the OS permits it.

On a busy machine the state → command trip is a chain of thread wake-ups in three processes
(the world's router, the agent's Zenoh and callback threads, its loop, and back), and under
the OS's normal time-sharing each wake-up may wait behind whatever else is runnable; under
``SCHED_FIFO`` every wake-up on the tick path runs before any time-shared process
(measured: docs/benchmarks.md, "Realtime on a busy machine").

A process calls :func:`realtime_priority` before it opens its session: the policy is set on
each of its threads (one may have started at import: numpy's BLAS), and every thread started
afterwards (Zenoh's runtime, the callback threads) inherits it. The kernel's real-time
throttling (``/proc/sys/kernel/sched_rt_runtime_us``, 95 % by default) keeps a share of
every CPU for time-shared processes, and the tick path sleeps between ticks, so it cannot
lock the machine up. Where the policy is not permitted
(neither root, ``CAP_SYS_NICE``, nor ``ulimit -r``), the process stays under normal
scheduling and says so in one line.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

__all__ = ["realtime_priority"]


def realtime_priority(priority: int) -> str | None:
    """Run this process's threads, and those it starts from now on, under ``SCHED_FIFO`` at
    ``priority`` (1-99; 0: leave the scheduling as it is). None when done or asked for
    nothing; otherwise why it was not (one line), the scheduling left unchanged."""
    if priority == 0:
        return None
    setter = getattr(os, "sched_setscheduler", None)
    if setter is None:
        return f"SCHED_FIFO priority {priority}: not on this OS; normal scheduling"
    param = os.sched_param(priority)
    try:
        setter(0, os.SCHED_FIFO, param)  # this thread first: if it may, every thread may
    except OSError as err:
        return (f"SCHED_FIFO priority {priority} not permitted ({err.strerror}; needs root, "
                f"CAP_SYS_NICE or `ulimit -r {priority}`); normal scheduling")
    tasks = Path("/proc/self/task")
    for task in tasks.iterdir() if tasks.is_dir() else ():
        with contextlib.suppress(ProcessLookupError):  # a thread that ended meanwhile
            setter(int(task.name), os.SCHED_FIFO, param)
    return None
