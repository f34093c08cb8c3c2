"""Measurements: tick rate from the clock, CPU per tick, memory per process, state -> cmd latency.

What an observer heard is kept raw (:class:`Heard`: arrival time, key, payload, the router's
stamp) and parsed here, after the run, so the observer's callbacks stay cheap.
"""

from __future__ import annotations

import itertools
import os
import statistics
import time
from collections import Counter, defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any, Literal

import numpy as np
import psutil

from swarm.wire.codec import decode_any

__all__ = [
    "CpuSnapshot",
    "CpuUsage",
    "Heard",
    "Latency",
    "LatencyStats",
    "MemorySample",
    "RoleMemory",
    "Stamp",
    "TickStats",
    "Topic",
    "clock_stats",
    "cpu_per_tick",
    "cpu_snapshot",
    "latency",
    "memory_by_role",
    "pct",
    "sample_memory",
]

Json = dict[str, Any]
Stamp = Literal["router", "arrival"]
Raw = tuple[float, str, bytes, int | None]
"""(arrival perf_counter s, key, payload, router HLC timestamp in ns since the epoch, or None)."""

_NS_BASE = int(time.time()) * 10**9  # Zenoh's NTP64 counts from the UNIX epoch


def _ntp_s(ns: int) -> float:
    """A router stamp (NTP64 as integer ns since the epoch) as s since this module loaded."""
    return (ns - _NS_BASE) / 1e9


def pct(values: Sequence[float], q: float) -> float | None:
    a = np.asarray(values, dtype=float)
    return float(np.percentile(a, q)) if a.size else None


def _ms(v: float | None) -> float | None:
    return None if v is None else 1e3 * v


class Topic(StrEnum):
    """What an observer can hear."""

    CLOCK = "clock"
    STATE = "state"
    CMD = "cmd"
    POSE = "pose"
    STATUS = "status"


@dataclass
class Heard:
    """The samples an observer got on one topic, unparsed."""

    raw: list[Raw] = field(default_factory=list)

    @property
    def router_stamped(self) -> bool:
        return bool(self.raw) and all(x[3] is not None for x in self.raw)

    def messages(self, stamp: Stamp = "arrival") -> list[tuple[float, Json]]:
        """(time, message); time = observer arrival, or the router's HLC stamp ("router").

        Zenoh routers timestamp every sample they route that has none (the default
        ``timestamping/enabled`` for routers), so "router" is when the run's router took the
        message in: free of the observer's own scheduling delays. Both clocks are in s.
        """
        if stamp == "router":
            return [(_ntp_s(ts), decode_any(b)) for _, _, b, ts in self.raw if ts is not None]
        return [(t, decode_any(b)) for t, _, b, _ in self.raw]


# ----------------------------------------------------------------------------- tick rate


@dataclass
class TickStats:
    """The tick rate seen in the ``world/clock`` messages of one run."""

    ticks_seen: int = 0
    stamp: str = "observer arrival"
    first_tick: int | None = None
    last_tick: int | None = None
    window: tuple[int, int] | None = None
    """Ticks [first, last] the steady rate is taken over (from ``warm`` of the run on)."""
    ticks_per_s: float | None = None
    tick_ms_p50: float | None = None
    tick_ms_p99: float | None = None
    tick_ms_max: float | None = None
    first_clock_t: float | None = None
    final_clock_t: float | None = None
    """When the final clock was heard, on the *observer's* clock (perf_counter s)."""
    ticks_per_s_observer_arrival: float | None = None


def _tick_stats(clock: Heard, steps: int, warm: float, stamp: Stamp) -> TickStats:
    ticks: dict[int, float] = {}
    final_t = None
    for t, m in clock.messages(stamp):
        if m.get("final"):
            final_t = t
            continue
        ticks.setdefault(m["tick"], t)
    if len(ticks) < 3:
        return TickStats(ticks_seen=len(ticks), final_clock_t=final_t)
    ks = sorted(ticks)
    k0 = next((k for k in ks if k >= max(1, int(warm * steps))), ks[0])
    window = [k for k in ks if k >= k0]
    t0, t1 = ticks[window[0]], ticks[window[-1]]
    gaps = [(ticks[b] - ticks[a]) / (b - a) for a, b in itertools.pairwise(window)]
    return TickStats(
        ticks_seen=len(ticks), first_tick=ks[0], last_tick=ks[-1],
        window=(window[0], window[-1]),
        ticks_per_s=(window[-1] - window[0]) / (t1 - t0) if t1 > t0 else None,
        tick_ms_p50=_ms(pct(gaps, 50)), tick_ms_p99=_ms(pct(gaps, 99)),
        tick_ms_max=_ms(max(gaps)) if gaps else None,
        first_clock_t=ticks[ks[0]], final_clock_t=final_t)


def clock_stats(clock: Heard, steps: int, warm: float = 0.05) -> TickStats:
    """Steady-state tick rate over ticks [warm, end), by the router's stamps when present."""
    arrival = _tick_stats(clock, steps, warm, "arrival")
    arrival.stamp = "observer arrival"
    if not clock.router_stamped:
        return arrival
    routed = _tick_stats(clock, steps, warm, "router")
    routed.stamp = "router"
    routed.ticks_per_s_observer_arrival = arrival.ticks_per_s
    routed.final_clock_t = arrival.final_clock_t  # compared with the launcher's output times
    return routed


# ----------------------------------------------------------------------------- CPU


def _thread_group(pid: int, tid: int, comm: str, main_comm: str) -> str:
    if tid == pid:
        return "python main"
    if comm == main_comm:  # threads started by Python keep the process's name
        return "python threads (zenoh callbacks)"
    return "zenoh " + comm.rstrip("0123456789").rstrip("-")  # rx, tx, net, acc, app


@dataclass(frozen=True)
class ProcCpu:
    role: str
    cpu: float
    """user + sys seconds."""
    sys: float
    threads: dict[str, float]
    """CPU seconds by thread group (python main, python callback threads, zenoh rx, ...)."""


@dataclass(frozen=True)
class CpuSnapshot:
    t: float
    procs: dict[int, ProcCpu]
    system_busy: float
    """CPU seconds the whole machine has been busy (every core, every process)."""


def cpu_snapshot(pids: dict[int, str]) -> CpuSnapshot:
    """CPU seconds (user + sys) of each process and of each of its thread groups."""
    procs: dict[int, ProcCpu] = {}
    for pid, role in pids.items():
        try:
            p = psutil.Process(pid)
            ct = p.cpu_times()
            groups: dict[str, float] = defaultdict(float)
            main_comm = Path(f"/proc/{pid}/comm").read_text().strip()
            for th in p.threads():
                try:
                    comm = Path(f"/proc/{pid}/task/{th.id}/comm").read_text().strip()
                except OSError:
                    comm = "?"
                groups[_thread_group(pid, th.id, comm, main_comm)] += th.user_time + th.system_time
            procs[pid] = ProcCpu(role, ct.user + ct.system, ct.system, dict(groups))
        except (psutil.Error, OSError):
            pass
    st = psutil.cpu_times()
    busy = (st.user + st.nice + st.system + getattr(st, "irq", 0.0)
            + getattr(st, "softirq", 0.0) + getattr(st, "steal", 0.0))
    return CpuSnapshot(time.perf_counter(), procs, busy)


@dataclass
class CpuUsage:
    """CPU per tick between two snapshots, by role (summed and per process) and thread group."""

    ticks: int
    wall_s: float
    per_role_ms_per_tick: dict[str, float]
    per_process_ms_per_tick: dict[str, float]
    threads_ms_per_tick_per_process: dict[str, dict[str, float]]
    ours_ms_per_tick: float
    """Every process of the run, and this one."""
    ours_sys_fraction: float | None
    cores_busy_ours: float | None
    cores_busy_foreign: float | None
    """Other processes on the machine in the same window (others share these cores)."""
    cores: int


def cpu_per_tick(a: CpuSnapshot, b: CpuSnapshot, ticks: int) -> CpuUsage | None:
    if ticks <= 0:
        return None
    roles: dict[str, float] = defaultdict(float)
    nproc: Counter[str] = Counter()
    groups: dict[str, dict[str, float]] = defaultdict(lambda: defaultdict(float))
    ours = sys_t = 0.0
    for pid, pb in b.procs.items():
        pa = a.procs.get(pid)
        if pa is None:
            continue
        d = pb.cpu - pa.cpu
        ours += d
        sys_t += pb.sys - pa.sys
        roles[pb.role] += d
        nproc[pb.role] += 1
        for g, v in pb.threads.items():
            groups[pb.role][g] += v - pa.threads.get(g, 0.0)
    wall = b.t - a.t
    busy = b.system_busy - a.system_busy
    return CpuUsage(
        ticks=ticks, wall_s=wall,
        per_role_ms_per_tick={r: 1e3 * v / ticks for r, v in sorted(roles.items())},
        per_process_ms_per_tick={r: 1e3 * v / ticks / nproc[r] for r, v in sorted(roles.items())},
        threads_ms_per_tick_per_process={
            r: {g: round(1e3 * v / ticks / nproc[r], 4)
                for g, v in sorted(gs.items(), key=lambda kv: -kv[1])}
            for r, gs in sorted(groups.items())},
        ours_ms_per_tick=1e3 * ours / ticks,
        ours_sys_fraction=sys_t / ours if ours > 0 else None,
        cores_busy_ours=ours / wall if wall > 0 else None,
        cores_busy_foreign=(busy - ours) / wall if wall > 0 else None,
        cores=os.cpu_count() or 1)


# ----------------------------------------------------------------------------- memory


@dataclass(frozen=True)
class MemorySample:
    pid: int
    role: str
    rss_mb: float
    uss_mb: float
    pss_mb: float
    threads: int


def sample_memory(pids: dict[int, str]) -> list[MemorySample]:
    out = []
    for pid, role in pids.items():
        try:
            p = psutil.Process(pid)
            m = p.memory_full_info()
            out.append(MemorySample(pid, role, m.rss / 2**20, m.uss / 2**20, m.pss / 2**20,
                                    p.num_threads()))
        except psutil.Error:
            pass
    return out


@dataclass(frozen=True)
class RoleMemory:
    n: int
    rss_mb_mean: float
    rss_mb_max: float
    uss_mb_mean: float
    uss_mb_max: float
    pss_mb_mean: float
    threads: int


def memory_by_role(samples: Iterable[MemorySample]) -> dict[str, RoleMemory]:
    by: dict[str, list[MemorySample]] = defaultdict(list)
    for s in samples:
        by[s.role].append(s)
    return {role: RoleMemory(n=len(v),
                             rss_mb_mean=statistics.fmean(s.rss_mb for s in v),
                             rss_mb_max=max(s.rss_mb for s in v),
                             uss_mb_mean=statistics.fmean(s.uss_mb for s in v),
                             uss_mb_max=max(s.uss_mb for s in v),
                             pss_mb_mean=statistics.fmean(s.pss_mb for s in v),
                             threads=max(s.threads for s in v))
            for role, v in sorted(by.items())}


# ----------------------------------------------------------------------------- latency


@dataclass(frozen=True)
class LatencyStats:
    """state(i, k) -> cmd(i, k) in ms, over every pair, and over the first cmd of each tick."""

    pairs: int
    p50_ms: float | None
    p90_ms: float | None
    p99_ms: float | None
    max_ms: float | None
    first_of_tick_p50_ms: float | None
    first_of_tick_p99_ms: float | None
    over_period: int | None = None
    """Commands later than one control period (wall ms), when the period was given."""


@dataclass(frozen=True)
class Latency:
    router: LatencyStats
    """Timed by the router's stamps (the primary figure)."""
    arrival: LatencyStats
    """The same pairs timed at the observer's callbacks."""


def _latency(state: Heard, cmd: Heard, stamp: Stamp, lo: int, hi: int | None,
             period_ms: float | None) -> LatencyStats:
    sent = {(m["id"], m["tick"]): t for t, m in state.messages(stamp)}
    lat: list[float] = []
    per_tick: dict[int, list[float]] = defaultdict(list)
    for t, m in cmd.messages(stamp):
        ts = sent.get((m["id"], m["tick"]))
        if ts is not None and lo <= m["tick"] and (hi is None or m["tick"] < hi):
            lat.append(1e3 * (t - ts))
            per_tick[m["tick"]].append(1e3 * (t - ts))
    first = [min(v) for v in per_tick.values()]
    return LatencyStats(pairs=len(lat), p50_ms=pct(lat, 50), p90_ms=pct(lat, 90),
                        p99_ms=pct(lat, 99), max_ms=max(lat) if lat else None,
                        first_of_tick_p50_ms=pct(first, 50), first_of_tick_p99_ms=pct(first, 99),
                        over_period=None if period_ms is None else sum(x > period_ms for x in lat))


def latency(state: Heard, cmd: Heard, lo: int = 10, hi: int | None = None,
            period_ms: float | None = None) -> Latency:
    """state(i, k) -> cmd(i, k) (``WheelCommand.tick`` is the tick of the state it answers),
    for ticks in [lo, hi); ``period_ms``: also count the commands later than it."""
    return Latency(router=_latency(state, cmd, "router", lo, hi, period_ms),
                   arrival=_latency(state, cmd, "arrival", lo, hi, period_ms))
