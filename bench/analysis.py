"""What a run's trajectory and messages say, after the run.

- :func:`trajectory_replay`: a runtime run's poses as the JSON the bare world replays;
- :func:`neighbourhood`: peers within R_s and peers in the 3×3 block of cells, per agent;
- :func:`received_runtime` / :func:`received_bare`: pose messages received per agent per tick;
- :func:`anatomy`: one lockstep tick split into its message phases (router stamps).
"""

from __future__ import annotations

import json
import statistics
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from swarm.wire.codec import decode
from swarm.wire.messages import AgentStatus

from .measure import Heard, Stamp, Topic, pct

__all__ = [
    "Neighbourhood",
    "Phase",
    "Received",
    "anatomy",
    "neighbourhood",
    "received_bare",
    "received_runtime",
    "trajectory_replay",
]

Json = dict[str, Any]


def _poses(npz: Path, steps: int) -> Any:
    with np.load(npz, allow_pickle=False) as z:
        return z["poses"][:steps]


def trajectory_replay(npz: Path, steps: int, dest: Path) -> Path:
    """The first ``steps`` poses of a run, [[[x, y, theta] per robot] per tick], as JSON."""
    dest.write_text(json.dumps(np.nan_to_num(_poses(npz, steps)).round(6).tolist()))
    return dest


@dataclass(frozen=True)
class Neighbourhood:
    """Means (and maxima) over agents and ticks."""

    neighbours_mean: float
    """Peers within R_s."""
    neighbours_max: int
    block_peers_mean: float
    """Peers in the agent's 3×3 block of cells (what its subscriptions can hear)."""
    block_peers_max: int


def neighbourhood(npz: Path, steps: int, R_s: float, size: float) -> Neighbourhood:
    """Peers within R_s and peers in the 3×3 block of cells of edge ``size``."""
    xy = _poses(npz, steps)[:, :, :2]
    n = xy.shape[1]
    d = np.linalg.norm(xy[:, :, None, :] - xy[:, None, :, :], axis=-1)
    off = ~np.eye(n, dtype=bool)
    nb = ((d < R_s) & off).sum(axis=2)
    c = np.floor(xy / size).astype(int)
    dc = np.abs(c[:, :, None, :] - c[:, None, :, :]).max(axis=-1)
    blk = ((dc <= 1) & off).sum(axis=2)
    return Neighbourhood(neighbours_mean=float(np.nanmean(nb)), neighbours_max=int(nb.max()),
                         block_peers_mean=float(blk.mean()), block_peers_max=int(blk.max()))


@dataclass(frozen=True)
class Received:
    """Pose messages an agent received per tick (summed over its peers), over the agents."""

    agents_reporting: int
    received_per_tick_mean: float | None
    received_per_tick_max: float | None = None
    status_neighbours_mean: float | None = None
    missed: int = 0
    """Missed deadlines (runtime: as its agents report them)."""


def received_runtime(status: Heard) -> Received:
    """From each agent's last ``AgentStatus`` (pose messages received per peer, to its tick)."""
    last: dict[int, AgentStatus] = {}
    for _, key, payload, _ in status.raw:
        m = decode(AgentStatus, payload, key)
        if m.id not in last or m.tick >= last[m.id].tick:
            last[m.id] = m
    per = [sum(p.count for p in m.received) / (m.tick + 1) for m in last.values()]
    return Received(
        agents_reporting=len(last),
        received_per_tick_mean=statistics.fmean(per) if per else None,
        received_per_tick_max=max(per) if per else None,
        status_neighbours_mean=statistics.fmean(len(m.neighbours) for m in last.values())
        if last else None,
        missed=sum(m.missed_deadlines for m in last.values()))


def received_bare(results: Iterable[Json]) -> Received:
    """From the bare agents' RESULT lines."""
    ag = [r for r in results if r.get("role") == "agent" and r.get("ticks")]
    per = [sum(r["received"].values()) / r["ticks"] for r in ag]
    return Received(agents_reporting=len(ag),
                    received_per_tick_mean=statistics.fmean(per) if per else None,
                    received_per_tick_max=max(per) if per else None,
                    missed=sum(r.get("missed", 0) for r in ag))


@dataclass(frozen=True)
class Phase:
    p50_us: float | None
    mean_us: float


def anatomy(heard: dict[Topic, Heard], steps: int) -> dict[str, Phase]:
    """Split each tick: clock(k) → states(k) → poses(k) → cmds(k) → clock(k+1).

    Times are the router's stamps (when each message entered the router), so a part such as
    "last cmd -> next clock" is router→world delivery + the world's work + world→router.
    """
    first: dict[tuple[Topic, int], float] = {}
    last: dict[tuple[Topic, int], float] = {}
    stamp: Stamp = "router" if heard[Topic.STATE].router_stamped else "arrival"
    for topic in (Topic.CLOCK, Topic.STATE, Topic.POSE, Topic.CMD):
        for t, m in heard[topic].messages(stamp):
            if m.get("final"):
                continue
            key = (topic, int(m["tick"]))
            first[key] = min(first.get(key, t), t)
            last[key] = max(last.get(key, t), t)
    parts: dict[str, list[float]] = defaultdict(list)
    for k in range(max(1, steps // 20), steps - 1):
        try:
            c0, c1 = first[(Topic.CLOCK, k)], first[(Topic.CLOCK, k + 1)]
            s0, s1 = first[(Topic.STATE, k)], last[(Topic.STATE, k)]
            p0, p1 = first[(Topic.POSE, k)], last[(Topic.POSE, k)]
            m0, m1 = first[(Topic.CMD, k)], last[(Topic.CMD, k)]
        except KeyError:
            continue
        parts["clock -> last state (world publishes)"].append(s1 - c0)
        parts["first state -> first pose (agent wakes, publishes)"].append(p0 - s0)
        parts["first pose -> last pose"].append(p1 - p0)
        parts["last pose -> first cmd (peer wait + control)"].append(m0 - p1)
        parts["first cmd -> last cmd"].append(m1 - m0)
        parts["last cmd -> next clock (world wakes, steps)"].append(c1 - m1)
        parts["whole tick"].append(c1 - c0)
    out = {}
    for name, v in parts.items():
        if v:
            p50 = pct(v, 50)
            out[name] = Phase(p50_us=None if p50 is None else 1e6 * p50,
                              mean_us=1e6 * statistics.fmean(v))
    return out
