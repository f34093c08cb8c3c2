"""What a run says: its tick rate, CPU per tick, memory, state -> cmd latency, the pose
messages its agents received, the neighbourhood and the phases of a tick.

An observer keeps what it hears raw (:class:`Heard`: arrival time, key, payload, the router's
stamp), so its callbacks stay cheap; everything is parsed here, after the run.
"""

from __future__ import annotations

import contextlib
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
from typing import Any

import numpy as np
import psutil

from swarm.analysis.timing import percentile
from swarm.sim.trajectory import Trajectory
from swarm.wire.codec import decode, decode_any
from swarm.wire.messages import AgentStatus

from .results import (
    CpuUsage,
    Latency,
    LatencyStats,
    Neighbourhood,
    Phase,
    Received,
    RoleMemory,
    RunSummary,
)

Json = dict[str, Any]
Pids = dict[int, str]
"""pid -> what it is ("agent", "world", "launcher", ...)."""
_NS_BASE = int(time.time()) * 10**9  # router stamps as s since this module loaded


def pct(values: Sequence[float], q: int) -> float | None:
    """swarm's percentile, None for no values (the JSON's null)."""
    return percentile(values, q) if len(values) else None


class Topic(StrEnum):
    """What an observer can hear."""

    CLOCK = "clock"
    STATE = "state"
    CMD = "cmd"
    POSE = "pose"
    STATUS = "status"


@dataclass
class Heard:
    """The samples an observer got on one topic, unparsed: (arrival perf_counter s, key,
    payload, the router's HLC stamp in ns since the epoch or None)."""

    raw: list[tuple[float, str, bytes, int | None]] = field(default_factory=list)

    @property
    def router_stamped(self) -> bool:
        """Every message heard carries the router's timestamp (the latency figures can be on its
        clock)."""
        return bool(self.raw) and all(x[3] is not None for x in self.raw)

    def messages(self, router: bool = False) -> list[tuple[float, Json]]:
        """(s, message): at the observer's arrival, or by the run's router's stamp (when it
        took the message in: free of the observer's own scheduling delays)."""
        if router:
            return [((ts - _NS_BASE) / 1e9, decode_any(b)) for _, _, b, ts in self.raw
                    if ts is not None]
        return [(t, decode_any(b)) for t, _, b, _ in self.raw]


def clock_stats(clock: Heard, steps: int, warm: float = 0.05) -> RunSummary:
    """The tick rate over ticks [warm * steps, end), by the router's stamps when every clock
    has one, else at the observer's arrivals."""
    router = clock.router_stamped
    ticks: dict[int, float] = {}
    for t, m in clock.messages(router):
        if not m.get("final"):
            ticks.setdefault(m["tick"], t)
    s = RunSummary(ticks_seen=len(ticks), stamp="router" if router else "observer arrival")
    if len(ticks) >= 3:
        window = [k for k in sorted(ticks) if k >= max(1, int(warm * steps))] or sorted(ticks)
        t0, t1 = ticks[window[0]], ticks[window[-1]]
        gaps = [1e3 * (ticks[b] - ticks[a]) / (b - a) for a, b in itertools.pairwise(window)]
        s.ticks_per_s = (window[-1] - window[0]) / (t1 - t0) if t1 > t0 else None
        s.tick_ms_p50, s.tick_ms_p99 = pct(gaps, 50), pct(gaps, 99)
    return s


def final_clock(clock: Heard) -> float | None:
    """When the final clock arrived (perf_counter s, to set beside the launcher's lines)."""
    return max((t for t, m in clock.messages() if m.get("final")), default=None)


# ----------------------------------------------------------------------------- CPU


@dataclass(frozen=True)
class ProcCpu:
    """One process's CPU time at a snapshot: its role, user + system s, system s, by thread
    group."""
    role: str
    cpu: float  # user + sys s
    sys: float
    threads: dict[str, float]  # CPU s by thread group (python main, zenoh rx, ...)


@dataclass(frozen=True)
class CpuSnapshot:
    """Every role process's CPU time, and the machine's, at one moment."""
    t: float
    procs: dict[int, ProcCpu]
    system_busy: float  # CPU s the whole machine has been busy


def _comm(path: str) -> str:
    try:
        return Path(path).read_text().strip()
    except OSError:
        return "?"


def _thread_group(pid: int, tid: int, main_comm: str) -> str:
    if tid == pid:
        return "python main"
    if (comm := _comm(f"/proc/{pid}/task/{tid}/comm")) == main_comm:
        return "python threads (zenoh callbacks)"  # threads Python starts keep its name
    return "zenoh " + comm.rstrip("0123456789").rstrip("-")  # rx, tx, net, acc, app


def cpu_snapshot(pids: Pids) -> CpuSnapshot:
    """CPU seconds (user + sys) of each process and of each of its thread groups."""
    procs: dict[int, ProcCpu] = {}
    for pid, role in pids.items():
        with contextlib.suppress(psutil.Error):
            p = psutil.Process(pid)
            ct, main_comm = p.cpu_times(), _comm(f"/proc/{pid}/comm")
            groups: dict[str, float] = defaultdict(float)
            for th in p.threads():
                groups[_thread_group(pid, th.id, main_comm)] += th.user_time + th.system_time
            procs[pid] = ProcCpu(role, ct.user + ct.system, ct.system, dict(groups))
    st = psutil.cpu_times()
    busy = st.user + st.nice + st.system + sum(getattr(st, k, 0.0)
                                               for k in ("irq", "softirq", "steal"))
    return CpuSnapshot(time.perf_counter(), procs, busy)


def cpu_per_tick(a: CpuSnapshot, b: CpuSnapshot, ticks: int) -> CpuUsage | None:
    """CPU ms per tick by role between two snapshots ``ticks`` apart (None for no ticks)."""
    if ticks <= 0:
        return None
    roles: dict[str, float] = defaultdict(float)
    nproc: Counter[str] = Counter()
    groups: dict[str, dict[str, float]] = defaultdict(lambda: defaultdict(float))
    sys_t = 0.0
    for pid, pb in b.procs.items():
        if (pa := a.procs.get(pid)) is not None:
            sys_t += pb.sys - pa.sys
            roles[pb.role] += pb.cpu - pa.cpu
            nproc[pb.role] += 1
            for g, v in pb.threads.items():
                groups[pb.role][g] += v - pa.threads.get(g, 0.0)
    ours, wall, busy = sum(roles.values()), b.t - a.t, b.system_busy - a.system_busy
    ms = {r: 1e3 * v / ticks for r, v in sorted(roles.items())}
    return CpuUsage(
        ticks=ticks, wall_s=wall, per_role_ms_per_tick=ms,
        per_process_ms_per_tick={r: v / nproc[r] for r, v in ms.items()},
        threads_ms_per_tick_per_process={
            r: {g: round(1e3 * v / ticks / nproc[r], 4)
                for g, v in sorted(gs.items(), key=lambda kv: -kv[1])}
            for r, gs in sorted(groups.items())},
        ours_ms_per_tick=1e3 * ours / ticks, ours_sys_fraction=sys_t / ours if ours > 0 else None,
        cores_busy_ours=ours / wall if wall > 0 else None,
        cores_busy_foreign=(busy - ours) / wall if wall > 0 else None,
        cores=os.cpu_count() or 1)


def steal_share(t0: Any, t1: Any) -> float | None:
    """The share of the machine's CPU time its host took back between two
    ``psutil.cpu_times()`` (``steal``: a virtual machine's vCPU waiting for a physical core),
    a stall no process caused."""
    # guest time is counted in user (and guest_nice in nice) already: not twice
    total = sum(v - getattr(t0, k) for k, v in t1._asdict().items()
                if k not in ("guest", "guest_nice"))
    return (t1.steal - t0.steal) / total if hasattr(t1, "steal") and total > 0 else None


def memory_by_role(pids: Pids) -> dict[str, RoleMemory]:
    """RSS, USS, PSS (MB) and threads of every process, by role."""
    by: dict[str, list[tuple[float, float, float, int]]] = defaultdict(list)
    for pid, role in pids.items():
        with contextlib.suppress(psutil.Error):
            p = psutil.Process(pid)
            m = p.memory_full_info()
            by[role].append((m.rss / 2**20, m.uss / 2**20, m.pss / 2**20, p.num_threads()))
    out = {}
    for role, v in sorted(by.items()):
        rss, uss, pss, threads = zip(*v, strict=True)
        out[role] = RoleMemory(n=len(v), rss_mb_mean=statistics.fmean(rss), rss_mb_max=max(rss),
                               uss_mb_mean=statistics.fmean(uss), uss_mb_max=max(uss),
                               pss_mb_mean=statistics.fmean(pss), threads=max(threads))
    return out


# ----------------------------------------------------------------------------- messages


def _latency(state: Heard, cmd: Heard, router: bool, lo: int, hi: int | None,
             period_ms: float | None) -> LatencyStats:
    sent = {(m["id"], m["tick"]): t for t, m in state.messages(router)}
    per_tick: dict[int, list[float]] = defaultdict(list)
    for t, m in cmd.messages(router):
        ts = sent.get((m["id"], m["tick"]))
        if ts is not None and lo <= m["tick"] and (hi is None or m["tick"] < hi):
            per_tick[m["tick"]].append(1e3 * (t - ts))
    lat, first = [x for v in per_tick.values() for x in v], [min(v) for v in per_tick.values()]
    return LatencyStats(pairs=len(lat), p50_ms=pct(lat, 50), p90_ms=pct(lat, 90),
                        p99_ms=pct(lat, 99), max_ms=max(lat) if lat else None,
                        first_of_tick_p50_ms=pct(first, 50), first_of_tick_p99_ms=pct(first, 99),
                        over_period=None if period_ms is None else sum(x > period_ms for x in lat))


def latency(state: Heard, cmd: Heard, lo: int = 10, hi: int | None = None,
            period_ms: float | None = None) -> Latency:
    """state(i, k) -> cmd(i, k) (a command's tick is that of the state it answers) over
    ticks [lo, hi); ``period_ms``: also count the commands later than it."""
    return Latency(router=_latency(state, cmd, True, lo, hi, period_ms),
                   arrival=_latency(state, cmd, False, lo, hi, period_ms))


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


def trajectory_replay(npz: Path, steps: int, dest: Path) -> Path:
    """A run's first ``steps`` poses, [[[x, y, theta] per robot] per tick], as the JSON the
    bare world replays."""
    poses = Trajectory.load(npz).poses[:steps]
    dest.write_text(json.dumps(np.nan_to_num(poses).round(6).tolist()))
    return dest


def neighbourhood(npz: Path, steps: int, R_s: float, size: float) -> Neighbourhood:
    """Peers within R_s and peers in the 3×3 block of cells of edge ``size``."""
    xy = Trajectory.load(npz).poses[:steps, :, :2]
    off = ~np.eye(xy.shape[1], dtype=bool)
    nb = ((np.linalg.norm(xy[:, :, None, :] - xy[:, None, :, :], axis=-1) < R_s) & off).sum(2)
    c = np.floor(xy / size).astype(int)
    blk = ((np.abs(c[:, :, None, :] - c[:, None, :, :]).max(axis=-1) <= 1) & off).sum(2)
    return Neighbourhood(neighbours_mean=float(np.nanmean(nb)), neighbours_max=int(nb.max()),
                         block_peers_mean=float(blk.mean()), block_peers_max=int(blk.max()))


PHASES = {  # name: (from (topic, first 0 or last 1 of the tick), to), ticks k and k + 1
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
    router = heard[Topic.STATE].router_stamped
    for topic in (Topic.CLOCK, Topic.STATE, Topic.POSE, Topic.CMD):
        for t, m in heard[topic].messages(router):
            if not m.get("final"):
                k = int(m["tick"])
                ends[(topic, 0, k)] = min(ends.get((topic, 0, k), t), t)
                ends[(topic, 1, k)] = max(ends.get((topic, 1, k), t), t)
    out = {}
    for name, ((ta, ea, da), (tb, eb, db)) in PHASES.items():
        v = [1e6 * (ends[(tb, eb, k + db)] - ends[(ta, ea, k + da)])
             for k in range(max(1, steps // 20), steps - 1)
             if (ta, ea, k + da) in ends and (tb, eb, k + db) in ends]
        if v:
            out[name] = Phase(p50_us=pct(v, 50), mean_us=statistics.fmean(v))
    return out
