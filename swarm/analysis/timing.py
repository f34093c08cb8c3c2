"""Realtime timing of the control loop, per robot: what a real robot would have felt.

For each command: its latency, the wall time from its state to the command, both as the
run's router stamped them when it took them in (one clock, and not the recorder's arrivals:
the recorder is not on the tick path, and its own scheduling delays are not the robots'; a
sample without a stamp is timed at its arrival), whether it came later than one
control period (a robot would have driven a whole period on the previous command), and
whether it was computed on a stale neighbour (a pose more than one control period older than
its state). From them: each robot's achieved control rate, latency p50 / p99 / max, and the
counts. Pure, and no numpy: the recorder feeds it, ``swarm log info`` and ``swarm up`` print
it.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass, field

from swarm.config.model import Config

__all__ = ["RobotTiming", "Timing", "format_timing", "late_warning",
           "percentile"]


def percentile(data: Sequence[float], q: int) -> float:
    """The q-th percentile (1 <= q <= 99) of ``data``, interpolated between the order
    statistics (``statistics.quantiles``' "inclusive" method: numpy's default "linear"); nan
    for no data. The project's one percentile: the benchmark's figures use it too."""
    if len(data) < 2:
        return data[0] if len(data) else math.nan
    return statistics.quantiles(data, n=100, method="inclusive")[q - 1]


@dataclass
class RobotTiming:
    commands: int = 0
    first_wall: int | None = None
    last_wall: int | None = None
    latencies_ms: list[float] = field(default_factory=list)
    late: int = 0
    stale: int = 0

    @property
    def rate_hz(self) -> float:
        """Commands per wall second between its first and last."""
        if self.first_wall is None or self.last_wall is None or self.commands < 2:
            return math.nan
        return (self.commands - 1) / ((self.last_wall - self.first_wall) / 1e9)

    def percentile(self, q: int) -> float:
        """The q-th percentile (1 <= q <= 99) of the latencies (:func:`percentile`)."""
        return percentile(self.latencies_ms, q)


class Timing:
    """Accumulates commands' timing over a realtime run."""

    def __init__(self, cfg: Config) -> None:
        self.period_ticks = cfg.control_period_ticks
        self.period_ms = 1e3 / cfg.realtime.control_rate / cfg.realtime.time_scale
        """One control period in wall milliseconds."""
        self.robots: dict[int, RobotTiming] = {}

    def add(self, robot: int, tick: int, cmd_wall: int, state_wall: int | None,
            neighbour_ticks: list[int]) -> tuple[float | None, bool, int]:
        """Count one command; returns its (latency ms or None, late, stale neighbours)."""
        r = self.robots.setdefault(robot, RobotTiming())
        r.commands += 1
        r.first_wall = cmd_wall if r.first_wall is None else r.first_wall
        r.last_wall = cmd_wall
        stale = sum(tick - tj > self.period_ticks for tj in neighbour_ticks)
        r.stale += stale > 0
        if state_wall is None:
            return None, False, stale
        latency = (cmd_wall - state_wall) / 1e6
        r.latencies_ms.append(latency)
        late = latency > self.period_ms
        r.late += late
        return latency, late, stale

    @property
    def commands(self) -> int:
        return sum(r.commands for r in self.robots.values())

    @property
    def late(self) -> int:
        return sum(r.late for r in self.robots.values())

    def all_latencies(self) -> list[float]:
        return [v for r in self.robots.values() for v in r.latencies_ms]

    def metadata(self) -> dict[str, str]:
        """The log's record of it (``swarm.analysis.timing``): flat strings, as MCAP metadata is."""
        out = {"period_ms": f"{self.period_ms:.3f}", "commands": str(self.commands),
               "late": str(self.late)}
        every = RobotTiming(latencies_ms=self.all_latencies())
        out |= {"p50_ms": f"{every.percentile(50):.3f}", "p99_ms": f"{every.percentile(99):.3f}",
                "max_ms": f"{max(every.latencies_ms, default=math.nan):.3f}"}
        for i, r in sorted(self.robots.items()):
            out[f"robot_{i}"] = (f"{r.commands} {r.rate_hz:.3f} {r.percentile(50):.3f} "
                                 f"{r.percentile(99):.3f} {r.late} {r.stale}")
        return out


def format_timing(meta: dict[str, str]) -> list[str]:
    """The lines ``swarm log info`` and ``swarm up`` print from :meth:`Timing.metadata`."""
    n, late = int(meta["commands"]), int(meta["late"])
    share = 100.0 * late / n if n else 0.0
    lines = [f"realtime timing: {n} commands, state -> command p50 {meta['p50_ms']} ms, p99 "
             f"{meta['p99_ms']} ms, max {meta['max_ms']} ms; {late} ({share:.2f} %) later than "
             f"one control period ({meta['period_ms']} ms)"]
    for key in sorted((k for k in meta if k.startswith("robot_")),
                      key=lambda k: int(k.split("_")[1])):
        cmds, rate, p50, p99, rlate, stale = meta[key].split()
        lines.append(f"  robot {key.split('_')[1]}: {cmds} commands at {rate} Hz, p50 {p50} ms, "
                     f"p99 {p99} ms, {rlate} late, {stale} on stale peers")
    return lines


def late_warning(meta: dict[str, str], fraction: float) -> str | None:
    """The warning ``swarm up`` prints when more than ``fraction`` of the commands came later
    than one control period, else None."""
    n, late = int(meta["commands"]), int(meta["late"])
    if not n or late / n <= fraction:
        return None
    return (f"warning: {100 * late / n:.2f} % of the commands came later than one control "
            f"period ({meta['period_ms']} ms), above [realtime] late_warning = "
            f"{100 * fraction:g} %")
