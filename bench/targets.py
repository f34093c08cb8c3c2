"""The brief's targets, each defined once: what is measured, the threshold, the baseline.

:func:`evaluate` checks every target against a :class:`~bench.results.Report`; the report
shows the verdicts of a section's targets beside its rows (by :attr:`Target.where`) and
lists them all at the end. A target whose section was not run is left out; one whose
figure is missing from a section that ran is missed.
"""

from __future__ import annotations

import operator
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from .results import LockstepRow, RealtimeResult, Report, SimRow, TargetResult
from .sections import PEERS
from .sim_speed import TARGET as SIM_TARGET

__all__ = ["TARGETS", "Target", "evaluate", "verdicts"]

Figure = Callable[[Report], float | None]
_OPS: dict[str, Callable[[float, float], bool]] = {
    ">=": operator.ge, "<=": operator.le, "<": operator.lt}


@dataclass(frozen=True)
class Target:
    name: str
    quantity: str  # what is measured, in words
    op: Literal[">=", "<=", "<"]
    threshold: float
    value: Figure
    unit: str = ""
    baseline: Figure | None = None  # the bare baseline's same figure, shown beside it
    ratio_vs_baseline: bool = False  # the value is a ratio to the baseline's
    where: str = ""  # the row the verdict is shown beside: "lockstep N=3", "memory", ...
    detail: Callable[[Report], str] | None = None

    @property
    def requirement(self) -> str:
        return (f"{self.op} {self.threshold:g}{'x baseline' if self.ratio_vs_baseline else ''}"
                f"{self.unit}")

    def check(self, r: Report) -> TargetResult | None:
        v = self.value(r)
        section = self.where.split()[0]
        if v is None and not {"lockstep": lambda: _ls(r, self.where) is not None,
                              "realtime": lambda: _rt(r, self.where) is not None,
                              "density": lambda: len(r.density) >= 2,
                              "memory": lambda: bool(r.memory),
                              "main": lambda: r.main is not None,
                              "sim": lambda: bool(r.sim)}[section]():
            return None
        return TargetResult(
            name=self.name, quantity=self.quantity, requirement=self.requirement, value=v,
            baseline=None if self.baseline is None else self.baseline(r),
            met=v is not None and _OPS[self.op](v, self.threshold),
            detail="" if self.detail is None else self.detail(r))


def _n(where: str) -> int:
    return int(where.rpartition("=")[2])


def _ls(r: Report, where: str) -> LockstepRow | None:
    return next((row for row in r.lockstep if _n(where) == row.N), None)


def _rt(r: Report, where: str) -> RealtimeResult | None:
    return next((rt for rt in r.realtime if _n(where) == rt.N), None)


def _sim(r: Report, n: int, path: str) -> SimRow | None:
    return next((row for row in r.sim if row.n == n and row.path == path), None)


def _ticks(where: str, side: Literal["runtime", "baseline"]) -> Figure:
    return lambda r: None if (row := _ls(r, where)) is None else getattr(row, side).ticks_per_s


def _best_bare(row: LockstepRow) -> tuple[str, float | None]:
    """The faster of the baseline and its agents-as-peers variant (where that was run): the
    best bare topology of the run."""
    peers = row.variants.get(PEERS)
    if peers is not None and (peers.ticks_per_s or 0) > (row.baseline.ticks_per_s or 0):
        return PEERS, peers.ticks_per_s
    return "baseline", row.baseline.ticks_per_s


def _over(a: float | None, b: float | None) -> float | None:
    return a / b if a and b else None


def _best_tick_ratio(where: str) -> Figure:
    """The runtime's tick time over the best bare topology's."""
    return lambda r: None if (row := _ls(r, where)) is None else \
        _over(_best_bare(row)[1], row.runtime.ticks_per_s)


def _best_detail(where: str) -> Callable[[Report], str]:
    def detail(r: Report) -> str:
        if (row := _ls(r, where)) is None:
            return ""
        name, tps = _best_bare(row)
        return f"against {name} ({tps or 0:.1f} ticks/s)"

    return detail


def _main(figure: Literal["ticks_per_s", "recorder_overhead"]) -> Figure:
    return lambda r: None if r.main is None else getattr(r.main, figure)


def _main_tick_ratio(r: Report) -> float | None:
    """The main job's tick time (start-up included) over the best bare topology's at N = 3."""
    row = _ls(r, "N=3")
    return _over(None if row is None else _best_bare(row)[1], _main("ticks_per_s")(r))


_Stat = Literal["p99_ms", "max_ms"]
_RATIOS: tuple[tuple[str, _Stat], ...] = (("p99", "p99_ms"), ("worst", "max_ms"))
"""The realtime figures held to 1.3x the baseline's (issue 20): the p99 and the worst."""


def _latency(where: str, side: Literal["runtime", "baseline"], stat: _Stat = "p99_ms"
             ) -> Figure:
    """A realtime run's state -> cmd figure (router stamps), ms."""
    return lambda r: None if (rt := _rt(r, where)) is None else \
        getattr(getattr(rt, side).router, stat)


def _latency_ratio(where: str, stat: _Stat) -> Figure:
    def figure(r: Report) -> float | None:
        mine, bare = _latency(where, "runtime", stat)(r), _latency(where, "baseline", stat)(r)
        return mine / bare if mine is not None and bare else None

    return figure


def _f(v: float | None) -> str:
    return "-" if v is None else f"{v:.1f}"


def _late_detail(where: str) -> Callable[[Report], str]:
    def detail(r: Report) -> str:
        if (rt := _rt(r, where)) is None:
            return ""
        mine, bare = rt.runtime.router, rt.baseline.router
        return (f"{_f(mine.p99_ms)} / {_f(bare.p99_ms)} ms p99, worst {_f(mine.max_ms)} / "
                f"{_f(bare.max_ms)} ms; later than one period ({rt.period_ms:g} ms): "
                f"{mine.over_period} / {bare.over_period} of {mine.pairs} / {bare.pairs}")

    return detail


def _density(r: Report) -> tuple[LockstepRow, LockstepRow] | None:
    """The smallest and the largest N of the density runs."""
    if len(r.density) < 2 or any(d.neighbourhood is None for d in r.density):
        return None
    return r.density[0], r.density[-1]


def _rx(row: LockstepRow) -> float | None:
    return row.received_runtime.received_per_tick_mean


def _rx_off_block(r: Report) -> float | None:
    """|rx - block peers| / (block peers + 1) at the largest N (rx: pose messages received
    per agent per tick; < 0.05: within 5 % of the block, plus 0.05 messages)."""
    if (ends := _density(r)) is None or ends[1].neighbourhood is None:
        return None
    b, rx = ends[1].neighbourhood.block_peers_mean, _rx(ends[1])
    return None if rx is None else abs(rx - b) / (b + 1)


def _rx_growth(r: Report) -> float | None:
    if (ends := _density(r)) is None:
        return None
    (d0, d1), rx0, rx1 = ends, _rx(ends[0]), _rx(ends[1])
    if not rx0 or rx1 is None or d0.N < 2:
        return None
    return (rx1 / rx0) / ((d1.N - 1) / (d0.N - 1))


def _density_detail(r: Report) -> str:
    if (ends := _density(r)) is None:
        return ""
    (d0, d1), rx0, rx1 = ends, _rx(ends[0]), _rx(ends[1])
    if not rx0 or rx1 is None:
        return "no pose counts"
    assert d0.neighbourhood is not None and d1.neighbourhood is not None
    b0, b1 = d0.neighbourhood.block_peers_mean, d1.neighbourhood.block_peers_mean
    nb0, nb1 = d0.neighbourhood.neighbours_mean, d1.neighbourhood.neighbours_mean
    return (f"rx x{rx1 / rx0:.2f} vs block peers x{b1 / b0:.2f}, nbrs x{nb1 / nb0:.2f}, "
            f"N-1 x{(d1.N - 1) / (d0.N - 1):.1f} (N {d0.N} -> {d1.N}); "
            f"rx {rx1:.2f} vs block peers {b1:.2f} at N={d1.N}")


def _agent_rss(baseline: bool) -> Figure:
    """The largest agent RSS of any runtime (or baseline) run, sampled mid-run."""
    return lambda r: max((m.rss_mb_max for run, roles in r.memory.items()
                          if ("baseline" in run) == baseline
                          for role, m in roles.items() if role == "agent"), default=None)


def _sim_rate(n: int, path: str) -> Figure:
    return lambda r: None if (row := _sim(r, n, path)) is None else row.command_rate


def _sim_detail(n: int) -> Callable[[Report], str]:
    def detail(r: Report) -> str:
        if (row := _sim(r, n, "vectorized")) is None or not row.inproc_rate:
            return ""
        return f"the simulation itself {row.inproc_rate:,.0f} robot-steps/s; baseline: --exact"

    return detail


_LAT = "of router stamp of cmd(i,k) - router stamp of state(i,k)"
TARGETS: tuple[Target, ...] = (
    Target("main job >= 1000 ticks/s", "swarm up configs/two_leaders.toml with its recorder: "
           "ticks / wall time from spawn to exit (start-up and summary included)",
           ">=", 1000, _main("ticks_per_s"), " ticks/s",
           baseline=_ticks("lockstep N=3", "baseline"), where="main"),
    Target("main job tick time <= 1.5x baseline",
           "the main job's wall time per tick (start-up included) / the best bare topology's "
           "tick time at N=3 (lockstep section)",
           "<=", 1.5, _main_tick_ratio, ratio_vs_baseline=True, where="main"),
    Target("recorder <= 15 % of the main job", "(wall with the recorder - wall with "
           "--no-record) / wall with the recorder, the main job",
           "<=", 0.15, _main("recorder_overhead"), where="main"),
    Target("lockstep N=3 >= 1000 ticks/s",
           "steady-state ticks/s of swarm up (world/clock, router stamps), N=3, lockstep",
           ">=", 1000, _ticks("lockstep N=3", "runtime"), " ticks/s",
           baseline=_ticks("lockstep N=3", "baseline"), where="lockstep N=3"),
    *(Target(f"lockstep N={n} tick time <= 1.5x baseline",
             f"tick time of swarm up / tick time of the best bare-Zenoh topology measured "
             f"(the baseline, or its agents-as-peers variant where run), N={n}",
             "<=", 1.5, _best_tick_ratio(f"lockstep N={n}"), ratio_vs_baseline=True,
             where=f"lockstep N={n}", detail=_best_detail(f"lockstep N={n}"))
      for n in (3, 12)),
    Target("lockstep N=50 >= 0.8x baseline ticks/s",
           "ticks/s of swarm up / ticks/s of the best bare-Zenoh topology measured, N=50, "
           "lockstep", ">=", 0.8,
           lambda r: None if not (x := _best_tick_ratio("lockstep N=50")(r)) else 1.0 / x,
           ratio_vs_baseline=True, where="lockstep N=50"),
    Target("realtime N=12 state->cmd p99 < 5 ms", f"p99 {_LAT}, N=12, realtime",
           "<", 5.0, _latency("realtime N=12", "runtime"), " ms",
           baseline=_latency("realtime N=12", "baseline"), where="realtime N=12"),
    *(Target(f"realtime N={n} state->cmd {what} <= 1.3x baseline",
             f"{what} {_LAT} of swarm up / the bare baseline's of the same run, N={n}, 50 Hz",
             "<=", 1.3, _latency_ratio(f"realtime N={n}", stat), ratio_vs_baseline=True,
             where=f"realtime N={n}", detail=_late_detail(f"realtime N={n}"))
      for n in (12, 3) for what, stat in _RATIOS),
    Target("pose rx/tick follows the 3x3 block",
           "|pose msgs received per agent per tick - peers in its 3x3 block| / (block + 1), "
           "largest N of the density runs",
           "<", 0.05, _rx_off_block, where="density", detail=_density_detail),
    Target("pose rx/tick grows with the neighbourhood, not N",
           "growth of pose msgs received per agent per tick / growth of N-1, smallest to "
           "largest N of the density runs", "<", 0.5, _rx_growth, where="density"),
    *(Target(f"swarm sim N={n} >= 10^6 robot-steps/s",
             f"robot-steps / wall time of the whole `swarm sim` command (start-up, file and "
             f"summary included), `swarm gen {n} --seed 1 --duration 20`",
             ">=", SIM_TARGET, _sim_rate(n, "vectorized"), " robot-steps/s",
             baseline=_sim_rate(n, "exact"), where="sim", detail=_sim_detail(n))
      for n in (100, 1000)),
    Target("agent RSS <= 50 MB", "largest RSS of an agent process of swarm up, sampled mid-run",
           "<=", 50.0, _agent_rss(False), " MB", baseline=_agent_rss(True), where="memory"),
)


def evaluate(r: Report, targets: tuple[Target, ...] = TARGETS) -> list[TargetResult]:
    """Every target whose section was run, with its verdict."""
    return [res for t in targets if (res := t.check(r)) is not None]


def verdicts(results: list[TargetResult], where: str,
             targets: tuple[Target, ...] = TARGETS) -> str:
    """The verdicts of the targets shown beside one row, e.g. ">= 1000 ticks/s: MET"."""
    names = {t.name: t for t in targets if t.where == where}
    shown = [x for x in results if x.name in names]
    reqs = [names[x.name].requirement for x in shown]
    # targets of one row that state the same requirement (one per N) go by their names
    return "; ".join(f"{req if reqs.count(req) == 1 else x.name}: "
                     f"{'MET' if x.met else 'MISSED'}" for x, req in zip(shown, reqs, strict=True))
