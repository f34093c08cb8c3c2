"""What a run says, read after it: tick rate, CPU per tick, memory, state -> cmd latency,
pose messages received, the neighbourhood, the phases of a tick.

An observer keeps what it hears raw (:class:`Heard`: arrival time, key, payload, the router's
stamp), so its callbacks stay cheap; everything is parsed here.
"""

from __future__ import annotations

import itertools
import json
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

from swarm.analysis.timing import percentile
from swarm.wire.codec import decode, decode_any
from swarm.wire.messages import AgentStatus

from .results import CpuUsage, Latency, LatencyStats, Neighbourhood, Phase, Received, RoleMemory

Json = dict[str, Any]
Stamp = Literal["router", "arrival"]
Raw = tuple[float, str, bytes, int | None]
"""(arrival perf_counter s, key, payload, router HLC stamp in ns since the epoch, or None)."""

_NS_BASE = int(time.time()) * 10**9  # router stamps as s since this module loaded


def pct(values: Sequence[float], q: int) -> float | None:
    """swarm's percentile, None for no values (the JSON's null)."""
    return percentile(values, q) if len(values) else None


def _scaled(v: float | None, by: float) -> float | None:
    return None if v is None else by * v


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
        """(s, message): at the observer's arrival, or by the run's router's stamp (when it
        took the message in: free of the observer's own scheduling delays)."""
        if stamp == "router":
            return [((ts - _NS_BASE) / 1e9, decode_any(b)) for _, _, b, ts in self.raw
                    if ts is not None]
        return [(t, decode_any(b)) for t, _, b, _ in self.raw]


@dataclass
class TickStats:
    """The steady tick rate seen in one run's ``world/clock``."""

    ticks_seen: int = 0
    stamp: str = "observer arrival"
    ticks_per_s: float | None = None
    tick_ms_p50: float | None = None
    tick_ms_p99: float | None = None
    final_clock_t: float | None = None  # when the final clock arrived (perf_counter s)


def _tick_stats(clock: Heard, steps: int, warm: float, stamp: Stamp) -> TickStats:
    ticks: dict[int, float] = {}
    final_t = None
    for t, m in clock.messages(stamp):
        if m.get("final"):
            final_t = t
        else:
            ticks.setdefault(m["tick"], t)
    if len(ticks) < 3:
        return TickStats(ticks_seen=len(ticks), final_clock_t=final_t)
    ks = sorted(ticks)
    window = [k for k in ks if k >= max(1, int(warm * steps))] or ks
    t0, t1 = ticks[window[0]], ticks[window[-1]]
    gaps = [(ticks[b] - ticks[a]) / (b - a) for a, b in itertools.pairwise(window)]
    return TickStats(ticks_seen=len(ticks), final_clock_t=final_t,
                     ticks_per_s=(window[-1] - window[0]) / (t1 - t0) if t1 > t0 else None,
                     tick_ms_p50=_scaled(pct(gaps, 50), 1e3),
                     tick_ms_p99=_scaled(pct(gaps, 99), 1e3))


def clock_stats(clock: Heard, steps: int, warm: float = 0.05) -> TickStats:
    """The tick rate over ticks [warm * steps, end), by the router's stamps when every clock
    has one; the final clock's time is always the arrival (compared with the launcher's
    output lines)."""
    arrival = _tick_stats(clock, steps, warm, "arrival")
    if not clock.router_stamped:
        return arrival
    routed = _tick_stats(clock, steps, warm, "router")
    routed.stamp, routed.final_clock_t = "router", arrival.final_clock_t
    return routed


# ----------------------------------------------------------------------------- CPU


@dataclass(frozen=True)
class ProcCpu:
    role: str
    cpu: float  # user + sys s
    sys: float
    threads: dict[str, float]  # CPU s by thread group (python main, zenoh rx, ...)


@dataclass(frozen=True)
class CpuSnapshot:
    t: float
    procs: dict[int, ProcCpu]
    system_busy: float  # CPU s the whole machine has been busy


def _thread_group(pid: int, tid: int, comm: str, main_comm: str) -> str:
    if tid == pid:
        return "python main"
    if comm == main_comm:  # threads started by Python keep the process's name
        return "python threads (zenoh callbacks)"
    return "zenoh " + comm.rstrip("0123456789").rstrip("-")  # rx, tx, net, acc, app


def _comm(path: str) -> str:
    try:
        return Path(path).read_text().strip()
    except OSError:
        return "?"


def cpu_snapshot(pids: dict[int, str]) -> CpuSnapshot:
    """CPU seconds (user + sys) of each process and of each of its thread groups."""
    procs: dict[int, ProcCpu] = {}
    for pid, role in pids.items():
        try:
            p = psutil.Process(pid)
            ct, main_comm = p.cpu_times(), _comm(f"/proc/{pid}/comm")
            groups: dict[str, float] = defaultdict(float)
            for th in p.threads():
                comm = _comm(f"/proc/{pid}/task/{th.id}/comm")
                groups[_thread_group(pid, th.id, comm, main_comm)] += th.user_time + th.system_time
            procs[pid] = ProcCpu(role, ct.user + ct.system, ct.system, dict(groups))
        except psutil.Error:
            pass
    st = psutil.cpu_times()
    busy = st.user + st.nice + st.system + sum(getattr(st, k, 0.0)
                                               for k in ("irq", "softirq", "steal"))
    return CpuSnapshot(time.perf_counter(), procs, busy)


def cpu_per_tick(a: CpuSnapshot, b: CpuSnapshot, ticks: int) -> CpuUsage | None:
    if ticks <= 0:
        return None
    roles: dict[str, float] = defaultdict(float)
    nproc: Counter[str] = Counter()
    groups: dict[str, dict[str, float]] = defaultdict(lambda: defaultdict(float))
    ours = sys_t = 0.0
    for pid, pb in b.procs.items():
        if (pa := a.procs.get(pid)) is None:
            continue
        ours += pb.cpu - pa.cpu
        sys_t += pb.sys - pa.sys
        roles[pb.role] += pb.cpu - pa.cpu
        nproc[pb.role] += 1
        for g, v in pb.threads.items():
            groups[pb.role][g] += v - pa.threads.get(g, 0.0)
    wall, busy = b.t - a.t, b.system_busy - a.system_busy
    return CpuUsage(
        ticks=ticks, wall_s=wall,
        per_role_ms_per_tick={r: 1e3 * v / ticks for r, v in sorted(roles.items())},
        per_process_ms_per_tick={r: 1e3 * v / ticks / nproc[r] for r, v in sorted(roles.items())},
        threads_ms_per_tick_per_process={
            r: {g: round(1e3 * v / ticks / nproc[r], 4)
                for g, v in sorted(gs.items(), key=lambda kv: -kv[1])}
            for r, gs in sorted(groups.items())},
        ours_ms_per_tick=1e3 * ours / ticks, ours_sys_fraction=sys_t / ours if ours > 0 else None,
        cores_busy_ours=ours / wall if wall > 0 else None,
        cores_busy_foreign=(busy - ours) / wall if wall > 0 else None,
        cores=os.cpu_count() or 1)


# ----------------------------------------------------------------------------- memory


@dataclass(frozen=True)
class MemorySample:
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
            out.append(MemorySample(role, m.rss / 2**20, m.uss / 2**20, m.pss / 2**20,
                                    p.num_threads()))
        except psutil.Error:
            pass
    return out


def memory_by_role(samples: Iterable[MemorySample]) -> dict[str, RoleMemory]:
    by: dict[str, list[MemorySample]] = defaultdict(list)
    for s in samples:
        by[s.role].append(s)
    return {role: RoleMemory(n=len(v), rss_mb_mean=statistics.fmean(s.rss_mb for s in v),
                             rss_mb_max=max(s.rss_mb for s in v),
                             uss_mb_mean=statistics.fmean(s.uss_mb for s in v),
                             uss_mb_max=max(s.uss_mb for s in v),
                             pss_mb_mean=statistics.fmean(s.pss_mb for s in v),
                             threads=max(s.threads for s in v))
            for role, v in sorted(by.items())}


# ----------------------------------------------------------------------------- latency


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
    """state(i, k) -> cmd(i, k) (a command's tick is that of the state it answers) over
    ticks [lo, hi); ``period_ms``: also count the commands later than it."""
    return Latency(router=_latency(state, cmd, "router", lo, hi, period_ms),
                   arrival=_latency(state, cmd, "arrival", lo, hi, period_ms))


# ----------------------------------------------------------------------------- poses


def received_runtime(status: Heard) -> Received:
    """From each agent's last ``AgentStatus`` (pose messages received per peer, to its tick)."""
    last: dict[int, AgentStatus] = {}
    for _, key, payload, _ in status.raw:
        m = decode(AgentStatus, payload, key)
        if m.id not in last or m.tick >= last[m.id].tick:
            last[m.id] = m
    per = [sum(p.count for p in m.received) / (m.tick + 1) for m in last.values()]
    return Received(agents_reporting=len(last),
                    received_per_tick_mean=statistics.fmean(per) if per else None,
                    received_per_tick_max=max(per, default=None),
                    status_neighbours_mean=statistics.fmean(len(m.neighbours)
                                                            for m in last.values())
                    if last else None,
                    missed=sum(m.missed_deadlines for m in last.values()))


def received_bare(results: Iterable[Json]) -> Received:
    """From the bare agents' RESULT lines."""
    ag = [r for r in results if r.get("role") == "agent" and r.get("ticks")]
    per = [sum(r["received"].values()) / r["ticks"] for r in ag]
    return Received(agents_reporting=len(ag),
                    received_per_tick_mean=statistics.fmean(per) if per else None,
                    received_per_tick_max=max(per, default=None),
                    missed=sum(r.get("missed", 0) for r in ag))


def _poses(npz: Path, steps: int) -> Any:
    with np.load(npz, allow_pickle=False) as z:
        return z["poses"][:steps]


def trajectory_replay(npz: Path, steps: int, dest: Path) -> Path:
    """A run's first ``steps`` poses, [[[x, y, theta] per robot] per tick], as the JSON the
    bare world replays."""
    dest.write_text(json.dumps(np.nan_to_num(_poses(npz, steps)).round(6).tolist()))
    return dest


def neighbourhood(npz: Path, steps: int, R_s: float, size: float) -> Neighbourhood:
    """Peers within R_s and peers in the 3×3 block of cells of edge ``size``."""
    xy = _poses(npz, steps)[:, :, :2]
    off = ~np.eye(xy.shape[1], dtype=bool)
    nb = ((np.linalg.norm(xy[:, :, None, :] - xy[:, None, :, :], axis=-1) < R_s) & off).sum(2)
    c = np.floor(xy / size).astype(int)
    blk = ((np.abs(c[:, :, None, :] - c[:, None, :, :]).max(axis=-1) <= 1) & off).sum(2)
    return Neighbourhood(neighbours_mean=float(np.nanmean(nb)), neighbours_max=int(nb.max()),
                         block_peers_mean=float(blk.mean()), block_peers_max=int(blk.max()))


_PHASES = {  # name: (from (topic, first or last of the tick), to), ticks k and k + 1
    "clock -> last state (world publishes)": ((Topic.CLOCK, 0, 0), (Topic.STATE, 1, 0)),
    "first state -> first pose (agent wakes, publishes)": ((Topic.STATE, 0, 0),
                                                           (Topic.POSE, 0, 0)),
    "first pose -> last pose": ((Topic.POSE, 0, 0), (Topic.POSE, 1, 0)),
    "last pose -> first cmd (peer wait + control)": ((Topic.POSE, 1, 0), (Topic.CMD, 0, 0)),
    "first cmd -> last cmd": ((Topic.CMD, 0, 0), (Topic.CMD, 1, 0)),
    "last cmd -> next clock (world wakes, steps)": ((Topic.CMD, 1, 0), (Topic.CLOCK, 0, 1)),
    "whole tick": ((Topic.CLOCK, 0, 0), (Topic.CLOCK, 0, 1)),
}


def anatomy(heard: dict[Topic, Heard], steps: int) -> dict[str, Phase]:
    """Each tick split: clock(k) -> states(k) -> poses(k) -> cmds(k) -> clock(k+1), by the
    router's stamps (when each message entered the router: "last cmd -> next clock" is
    router -> world delivery + the world's work + world -> router)."""
    ends: dict[tuple[Topic, int, int], float] = {}  # (topic, 0 first / 1 last, tick)
    stamp: Stamp = "router" if heard[Topic.STATE].router_stamped else "arrival"
    for topic in (Topic.CLOCK, Topic.STATE, Topic.POSE, Topic.CMD):
        for t, m in heard[topic].messages(stamp):
            if not m.get("final"):
                k = int(m["tick"])
                ends[(topic, 0, k)] = min(ends.get((topic, 0, k), t), t)
                ends[(topic, 1, k)] = max(ends.get((topic, 1, k), t), t)
    out = {}
    for name, ((ta, ea, da), (tb, eb, db)) in _PHASES.items():
        v = [ends[(tb, eb, k + db)] - ends[(ta, ea, k + da)]
             for k in range(max(1, steps // 20), steps - 1)
             if all((t, e, k + d) in ends for t, e, d in ((ta, ea, da), (tb, eb, db)))]
        if v:
            out[name] = Phase(p50_us=_scaled(pct(v, 50), 1e6), mean_us=1e6 * statistics.fmean(v))
    return out
