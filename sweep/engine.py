"""Where a sweep's points run: this machine's cores, or a Dask cluster given by address.

Both are a :class:`concurrent.futures.Executor`, so the sweep has one loop: a
``ProcessPoolExecutor`` (one process per core by default, each importing the fast sim once
and keeping its compiled law for every later point), or ``distributed``'s own
``concurrent.futures`` face of a ``Client`` for a sweep that outgrows one machine — its
scheduler places the points on its workers, which need this project installed (the same
version: they import :func:`sweep.figures.run_point` by name). ``distributed`` is an
optional dependency (``pip install 'swarm[cluster]'``).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
import os
import signal
from collections.abc import Iterator

from bus.process import die_with_parent

from .grid import SweepError

__all__ = ["default_jobs", "executor"]

_CONNECT_TIMEOUT = "10s"


def default_jobs() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (
        os.cpu_count() or 1)


def _worker_start(parent: int) -> None:
    """A pool worker: Ctrl-C is the sweep's to handle (it cancels what is queued), and the
    kernel ends the worker when the sweep's process dies, SIGKILL included."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent)


@contextlib.contextmanager
def _local(jobs: int) -> Iterator[cf.Executor]:
    # spawn, not fork: a fresh interpreter per worker, whatever threads this process runs
    # (tqdm's monitor, numba's), on every platform alike.
    with cf.ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn"),
                                initializer=_worker_start, initargs=(os.getpid(),)) as pool:
        yield pool


@contextlib.contextmanager
def _cluster(address: str) -> Iterator[cf.Executor]:
    try:
        from distributed import Client
    except ImportError:
        raise SweepError(f"--cluster {address}: needs the optional dependency distributed "
                         "(pip install 'swarm[cluster]')") from None
    try:
        client = Client(address, timeout=_CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as err:
        raise SweepError(f"--cluster {address}: cannot connect ({err})") from None
    with client, client.get_executor(pure=False) as ex:
        yield ex


def executor(jobs: int, cluster: str | None) -> contextlib.AbstractContextManager[cf.Executor]:
    """The executor of a sweep: ``jobs`` local processes, or the cluster at ``cluster``."""
    return _cluster(cluster) if cluster is not None else _local(jobs)
