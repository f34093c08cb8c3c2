"""The benchmark's own logic, without starting any run (but the last test, which runs one
lockstep pair through the harness): configs and plans, tick and latency statistics from
what an observer heard, CPU per tick, the targets, the printed report, the bare baseline's
imports."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bench.bare import BarePlan
from bench.harness import ROOT, Quiet, write_config
from bench.measure import (
    CpuSnapshot,
    Heard,
    ProcCpu,
    clock_stats,
    cpu_per_tick,
    final_clock,
    latency,
    pct,
)
from bench.report import print_report
from bench.results import LockstepRow, Received, Report, RunSummary, SimRow
from bench.sections import LOCKSTEP_RUNTIME, PEERS, Context, lockstep_pair
from bench.targets import TARGETS, evaluate, verdicts
from swarm.wire.cells import cell_size


def _clock(ticks: list[int], period: float, stamped: bool = True, final: bool = True) -> Heard:
    raw = []
    for k in ticks:
        ns = int((1000 + k * period) * 1e9) + 1_700_000_000 * 10**9
        raw.append((k * period * 2, "c", json.dumps({"tick": k, "final": False}).encode(),
                    ns if stamped else None))
    if final:
        raw.append((len(ticks) * period * 2, "c", b'{"tick": -1, "final": true}',
                    raw[-1][3]))
    return Heard(raw)


def test_config_values_come_from_the_generated_config(tmp_path: Path) -> None:
    bc = write_config(tmp_path / "c.toml", 5, spacing=200, duration=1.5, seed=3,
                      realtime={"control_rate": 25.0}, zenoh_table={"a/b": True})
    plan = bc.plan
    assert len(plan.ids) == 5 and plan.steps == round(1.5 / plan.dt)
    assert plan.cell_size == cell_size(bc.cfg.potential.R_s, bc.cfg.robot.max_speed,
                                       bc.cfg.run.dt)
    assert bc.cfg.realtime.control_rate == 25.0 and bc.cfg.zenoh == {"a/b": True}
    again = BarePlan.load(plan.dump(tmp_path / "p.json"))
    assert again == plan
    assert not again.lockstep and again.control_rate == 25.0 and again.ids == bc.cfg.robot_ids
    v = bc.variant("v", realtime={"priority": 0})  # a variant changes one entry, keeps others
    assert v.cfg.realtime.priority == 0 and v.cfg.realtime.control_rate == 25.0


def test_percentiles_are_swarms_interpolated_ones() -> None:
    data = list(np.random.default_rng(1).exponential(2.0, 501))
    for q in (50, 90, 99):
        assert pct(data, q) == pytest.approx(float(np.percentile(data, q)), rel=1e-12)
    assert pct([3.0], 99) == 3.0 and pct([], 50) is None


def test_clock_stats_uses_router_stamps_over_the_steady_window() -> None:
    s = clock_stats(_clock(list(range(100)), 0.002), steps=100)
    assert s.stamp == "router"
    assert s.ticks_per_s == pytest.approx(500, rel=1e-6)
    assert s.tick_ms_p50 == pytest.approx(2.0, rel=1e-4)
    clock = _clock(list(range(100)), 0.002)
    assert final_clock(clock) == pytest.approx(0.4)  # the arrival, not the router's stamp
    arrival = clock_stats(_clock(list(range(100)), 0.002, stamped=False), steps=100)
    assert arrival.stamp == "observer arrival"
    assert arrival.ticks_per_s == pytest.approx(250, rel=1e-6)
    assert clock_stats(_clock([0, 1], 0.01), steps=100).ticks_per_s is None


def test_latency_pairs_state_and_cmd_of_the_same_robot_and_tick() -> None:
    def heard(kind: str, delay: float) -> Heard:
        return Heard([(k + delay, kind, json.dumps({"id": i, "tick": k}).encode(), None)
                      for k in range(20) for i in (1, 2)])

    lat = latency(heard("state", 0.0), heard("cmd", 0.003), lo=10)
    assert lat.arrival.pairs == 20 and lat.router.pairs == 0
    assert lat.arrival.p50_ms == pytest.approx(3.0) and lat.arrival.max_ms == pytest.approx(3.0)


def test_cpu_per_tick_by_role_and_per_process() -> None:
    a = CpuSnapshot(0.0, {1: ProcCpu("agent", 1.0, 0.1, {"python main": 1.0}),
                          2: ProcCpu("agent", 2.0, 0.2, {"python main": 2.0})}, 10.0)
    b = CpuSnapshot(1.0, {1: ProcCpu("agent", 1.1, 0.1, {"python main": 1.1}),
                          2: ProcCpu("agent", 2.3, 0.2, {"python main": 2.3})}, 10.6)
    c = cpu_per_tick(a, b, ticks=100)
    assert c is not None
    assert c.per_role_ms_per_tick["agent"] == pytest.approx(4.0)
    assert c.per_process_ms_per_tick["agent"] == pytest.approx(2.0)
    assert c.cores_busy_ours == pytest.approx(0.4)
    assert c.cores_busy_foreign == pytest.approx(0.2)
    assert cpu_per_tick(a, b, ticks=0) is None


def _summary(tps: float | None) -> RunSummary:
    return RunSummary(ticks_per_s=tps, ticks_per_s_runs=[tps], tick_ms_p50=None,
                      tick_ms_p99=None, ticks_seen=0, stamp="router", cpu=None,
                      cores_busy_foreign_runs=[])


def _row(runtime: float | None, baseline: float, **kw: object) -> LockstepRow:
    rx = Received(agents_reporting=3, received_per_tick_mean=2.0)
    return LockstepRow(N=3, spacing_cm=200, steps=300, duration_s=3, repeats=1, R_s=500,
                       cell_size=502.8, runtime=_summary(runtime), baseline=_summary(baseline),
                       tick_time_ratio_runtime_over_baseline=None, memory_runtime={},
                       memory_baseline={}, received_runtime=rx, received_baseline=rx,
                       neighbourhood=None, **kw)  # type: ignore[arg-type]


def test_each_target_once_and_only_for_the_sections_run() -> None:
    assert len({t.name for t in TARGETS}) == len(TARGETS)
    report = Report(code={}, machine={}, commands={}, lockstep=[_row(1200.0, 1500.0)])
    results = evaluate(report)
    assert [r.name for r in results] == ["lockstep N=3 >= 1000 ticks/s",
                                         "lockstep N=3 tick time <= 1.5x baseline"]
    assert all(r.met for r in results) and results[0].baseline == 1500.0
    assert verdicts(results, "lockstep N=3") == ">= 1000 ticks/s: MET; <= 1.5x baseline: MET"
    report.lockstep[0].runtime = _summary(None)  # the run failed: missed, not left out
    assert not evaluate(report)[0].met


def test_the_bare_baseline_imports_neither_pydantic_nor_numpy() -> None:
    code = ("import sys, bench.bare; "
            "print(sorted(m for m in ('pydantic', 'numpy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=60, check=True)
    assert out.stdout.strip() == "[]"


def test_tick_time_is_against_the_faster_bare_topology_and_sim_rates_the_command() -> None:
    """The agents-as-peers variant, where faster, is the tick-time yardstick; the swarm sim
    targets read the whole command's rate, the exact path's beside it."""
    row = _row(1000.0, 1200.0, variants={PEERS: _summary(1600.0)})
    sim = [SimRow(n=1000, path="vectorized", config="g", ticks=2000, robot_steps=2_000_000,
                  command_s=2.5, inproc_sim_s=1.0),
           SimRow(n=1000, path="exact", config="g", ticks=100, robot_steps=100_000,
                  command_s=10.0, inproc_sim_s=9.0)]
    got = {r.name: r for r in evaluate(Report(code={}, machine={}, commands={},
                                              lockstep=[row], sim=sim))}
    ratio = got["lockstep N=3 tick time <= 1.5x baseline"]
    assert ratio.value == pytest.approx(1.6) and not ratio.met and PEERS in ratio.detail
    s = got["swarm sim N=1000 >= 10^6 robot-steps/s"]
    assert s.value == pytest.approx(8e5) and s.baseline == pytest.approx(1e4) and not s.met
    assert "2,000,000" in s.detail
    assert got["swarm sim N=100 >= 10^6 robot-steps/s"].value is None  # measured, missed


def test_the_report_prints_every_row_and_its_figures(capsys: pytest.CaptureFixture[str]) -> None:
    row = _row(1000.0, 1200.0, variants={PEERS: _summary(1600.0)})
    sim = [SimRow(n=100, path=p, config="g", ticks=2000, robot_steps=200_000, command_s=c,
                  inproc_sim_s=i) for p, c, i in (("vectorized", 1.25, 0.08), ("exact", 10.0, 8.0))]
    report = Report(code={"commit": "abc", "uncommitted_runtime_changes": []}, machine={},
                    commands={}, lockstep=[row], sim=sim)
    report.targets = evaluate(report)
    print_report(report)
    out = capsys.readouterr().out
    assert "1000.0" in out and "1200.0" in out and "1600.0" in out  # runtime, bare, variant
    assert f"bare + {PEERS}" in out and "x100.0" in out  # the sim speed-ups, from the rows
    assert "160000" in out and "lockstep N=3 tick time <= 1.5x baseline" in out


@pytest.mark.slow
def test_one_harness_runs_both_sides_and_their_variants(tmp_path: Path) -> None:
    """A short N = 3 lockstep pair: swarm up, the baseline replaying its trajectory, the
    runtime's variants and one of the baseline's, all real processes."""
    ctx = Context(work=tmp_path, results=tmp_path, quiet=Quiet(max_wait=0))
    row = lockstep_pair(ctx, 3, 200, 1.0, 7, "t", variants=("direct callbacks",))
    assert row.runtime.rc == [0] and not row.baseline.errors and not row.baseline.timed_out
    assert row.runtime.ticks_per_s and row.baseline.ticks_per_s
    assert row.received_runtime.agents_reporting == row.received_baseline.agents_reporting == 3
    assert list(row.runtime_variants) == list(LOCKSTEP_RUNTIME)
    assert all(v.ticks_per_s for v in [*row.runtime_variants.values(), *row.variants.values()])
