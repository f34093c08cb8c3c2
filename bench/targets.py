"""The brief's targets, each defined once (:data:`TARGETS`): what is measured, the threshold,
the baseline's same figure.

:func:`evaluate` checks every target against a :class:`~bench.results.Report`; the report
shows the verdicts of a section's targets beside its rows (by :attr:`Target.where`) and
lists them all at the end. A target whose section was not run is left out; one whose
figure is missing from a section that ran is missed.
"""

from __future__ import annotations

import operator
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

from .results import LockstepRow, RealtimeResult, Report, SimRow, TargetResult
from .sections import PEERS
from .sim_speed import TARGET as SIM_TARGET

Figure = Callable[[Report], Any]
_OPS = {">=": operator.ge, "<=": operator.le, "<": operator.lt}


@dataclass(frozen=True)
class Target:
    """One target of the brief: what is measured, the bound, where its verdict is shown."""
    name: str
    quantity: str  # what is measured, in words
    op: Literal[">=", "<=", "<"]
    threshold: float
    value: Figure
    unit: str = ""
    baseline: Figure | None = None  # the bare baseline's same figure, shown beside it
    ratio_vs_baseline: bool = False  # the value is a ratio to the baseline's
    where: str = ""  # the row the verdict is shown beside: "lockstep N=3", "memory", ...
    detail: Figure | None = None  # words beside the verdict

    @property
    def requirement(self) -> str:
        """The bound in words: ``>= 10 Hz``, ``<= 1.5x baseline``."""
        return (f"{self.op} {self.threshold:g}{'x baseline' if self.ratio_vs_baseline else ''}"
                f"{self.unit}")

    def check(self, r: Report) -> TargetResult | None:
        """The verdict on this report (None when its section did not run)."""
        v = self.value(r)
        section, _, n = self.where.partition(" N=")
        rows = getattr(r, section)  # did the section run (then a missing figure is a miss)?
        ran = any(int(n) == x.N for x in rows) if n else (
            len(rows) >= 2 if section == "density" else bool(rows))
        if v is None and not ran:
            return None
        return TargetResult(
            name=self.name, quantity=self.quantity, requirement=self.requirement, value=v,
            baseline=None if self.baseline is None else self.baseline(r),
            met=v is not None and _OPS[self.op](v, self.threshold),
            detail="" if self.detail is None else self.detail(r) or "")


def _at(section: str, n: int, figure: Callable[[Any], Any], path: str = "") -> Figure:
    """A figure of the section's row at N = n (sim rows: on ``path``); None: no such row."""
    def at(x: Any) -> bool:
        return (x.n, x.path) == (n, path) if path else bool(n == x.N)

    return lambda r: next((figure(x) for x in getattr(r, section) if at(x)), None)


def _main(figure: str) -> Figure:
    return lambda r: None if r.main is None else getattr(r.main, figure)


def over(a: float | None, b: float | None) -> float | None:
    """``a / b``, None when either is missing or zero."""
    return a / b if a and b else None


def _f(v: float | None) -> str:
    return "-" if v is None else f"{v:.1f}"


def _best_bare(row: LockstepRow) -> tuple[str, float | None]:
    """The faster of the baseline and its agents-as-peers variant (where that was run): the
    best bare topology of the run."""
    peers = row.variants.get(PEERS)
    if peers is not None and (peers.ticks_per_s or 0) > (row.baseline.ticks_per_s or 0):
        return PEERS, peers.ticks_per_s
    return "baseline", row.baseline.ticks_per_s


def _best_ratio(row: LockstepRow) -> float | None:
    """The runtime's tick time over the best bare topology's."""
    return over(_best_bare(row)[1], row.runtime.ticks_per_s)


def _best_detail(row: LockstepRow) -> str:
    name, tps = _best_bare(row)
    return f"against {name} ({tps or 0:.1f} ticks/s)"


def _late_detail(rt: RealtimeResult) -> str:
    mine, bare = rt.runtime.router, rt.baseline.router
    return (f"{_f(mine.p99_ms)} / {_f(bare.p99_ms)} ms p99, worst {_f(mine.max_ms)} / "
            f"{_f(bare.max_ms)} ms; later than one period ({rt.period_ms:g} ms): "
            f"{mine.over_period} / {bare.over_period} of {mine.pairs} / {bare.pairs}")


def _density(r: Report) -> tuple[LockstepRow, LockstepRow] | None:
    """The smallest and the largest N of the density runs."""
    if len(r.density) < 2 or any(d.neighbourhood is None for d in r.density):
        return None
    return r.density[0], r.density[-1]


def _rx(row: LockstepRow) -> float | None:
    """Pose messages received per agent per tick."""
    return row.received_runtime.received_per_tick_mean


def _rx_off_block(r: Report) -> float | None:
    """|rx - block peers| / (block peers + 1) at the largest N (< 0.05: within 5 % of the
    block, plus 0.05 messages)."""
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


def _sim_detail(row: SimRow) -> str:
    if not row.inproc_rate:
        return ""
    return f"the simulation itself {row.inproc_rate:,.0f} robot-steps/s; baseline: --exact"


def _latency_ratio(stat: str) -> Callable[[RealtimeResult], float | None]:
    """The runtime's figure over the baseline's of the same run (router stamps)."""
    def ratio(rt: RealtimeResult) -> float | None:
        mine, bare = getattr(rt.runtime.router, stat), getattr(rt.baseline.router, stat)
        return mine / bare if mine is not None and bare else None

    return ratio


_LAT = "of router stamp of cmd(i,k) - router stamp of state(i,k)"
TARGETS: tuple[Target, ...] = (
    Target("main job >= 1000 ticks/s", "swarm up configs/two_leaders.toml with its recorder: "
           "ticks / wall time from spawn to exit (start-up and summary included)",
           ">=", 1000, _main("ticks_per_s"), " ticks/s",
           baseline=_at("lockstep", 3, lambda x: x.baseline.ticks_per_s), where="main"),
    Target("main job tick time <= 1.5x baseline",
           "the main job's wall time per tick (start-up included) / the best bare topology's "
           "tick time at N=3 (lockstep section)", "<=", 1.5,
           lambda r: over(_at("lockstep", 3, lambda x: _best_bare(x)[1])(r),
                           _main("ticks_per_s")(r)),
           ratio_vs_baseline=True, where="main"),
    Target("recorder <= 15 % of the main job", "(wall with the recorder - wall with "
           "--no-record) / wall with the recorder, the main job",
           "<=", 0.15, _main("recorder_overhead"), where="main"),
    Target("lockstep N=3 >= 1000 ticks/s",
           "steady-state ticks/s of swarm up (world/clock, router stamps), N=3, lockstep",
           ">=", 1000, _at("lockstep", 3, lambda x: x.runtime.ticks_per_s), " ticks/s",
           baseline=_at("lockstep", 3, lambda x: x.baseline.ticks_per_s), where="lockstep N=3"),
    *(Target(f"lockstep N={n} tick time <= 1.5x baseline",
             f"tick time of swarm up / tick time of the best bare-Zenoh topology measured "
             f"(the baseline, or its agents-as-peers variant where run), N={n}",
             "<=", 1.5, _at("lockstep", n, _best_ratio), ratio_vs_baseline=True,
             where=f"lockstep N={n}", detail=_at("lockstep", n, _best_detail))
      for n in (3, 12)),
    Target("lockstep N=50 >= 0.8x baseline ticks/s",
           "ticks/s of swarm up / ticks/s of the best bare-Zenoh topology measured, N=50, "
           "lockstep", ">=", 0.8, _at("lockstep", 50, lambda x: over(1.0, _best_ratio(x))),
           ratio_vs_baseline=True, where="lockstep N=50"),
    Target("realtime N=12 state->cmd p99 < 5 ms", f"p99 {_LAT}, N=12, realtime",
           "<", 5.0, _at("realtime", 12, lambda x: x.runtime.router.p99_ms), " ms",
           baseline=_at("realtime", 12, lambda x: x.baseline.router.p99_ms),
           where="realtime N=12"),
    *(Target(f"realtime N={n} state->cmd {what} <= 1.3x baseline",
             f"{what} {_LAT} of swarm up / the bare baseline's of the same run, N={n}, 50 Hz",
             "<=", 1.3, _at("realtime", n, _latency_ratio(stat)), ratio_vs_baseline=True,
             where=f"realtime N={n}", detail=_at("realtime", n, _late_detail))
      # issue 20: the p99 and the worst held to 1.3x the baseline's
      for n in (12, 3) for what, stat in (("p99", "p99_ms"), ("worst", "max_ms"))),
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
             ">=", SIM_TARGET, _at("sim", n, lambda x: x.command_rate, "vectorized"),
             " robot-steps/s", baseline=_at("sim", n, lambda x: x.command_rate, "exact"),
             where="sim", detail=_at("sim", n, _sim_detail, "vectorized"))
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
