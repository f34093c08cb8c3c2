"""The printed tables and the JSON file of a :class:`~bench.results.Report`."""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path
from typing import Any

from .results import LatencyStats, LockstepRow, Profiled, Report
from .sim_speed import table_of
from .targets import verdicts

__all__ = ["print_report", "write_json"]


def write_json(r: Report, path: Path) -> None:
    path.write_text(json.dumps(dataclasses.asdict(r), indent=1, default=str))


def f(v: Any, nd: int = 1) -> str:
    return "-" if v is None else f"{v:.{nd}f}" if isinstance(v, float) else str(v)


def _target(r: Report, where: str) -> None:
    if tgt := verdicts(r.targets, where):
        print(f"  target {tgt}")


def _lockstep(r: Report, title: str, rows: list[LockstepRow], section: str) -> None:
    print(f"\n== {title} ==\n{'N':>3} {'spacing':>7} {'ticks':>5} {'rep':>3} | "
          f"{'runtime t/s':>11} {'p50 ms':>7} {'p99 ms':>7} | {'bare t/s':>8} {'p50 ms':>7} "
          f"{'p99 ms':>7} | {'ratio':>5} | target")
    for row in rows:
        a, b = row.runtime, row.baseline
        print(f"{row.N:>3} {row.spacing_cm:>7g} {row.steps:>5} {row.repeats:>3} | "
              f"{f(a.ticks_per_s):>11} {f(a.tick_ms_p50, 2):>7} {f(a.tick_ms_p99, 2):>7} | "
              f"{f(b.ticks_per_s):>8} {f(b.tick_ms_p50, 2):>7} {f(b.tick_ms_p99, 2):>7} | "
              f"{f(row.tick_time_ratio_runtime_over_baseline, 2):>5} | "
              f"{verdicts(r.targets, f'{section} N={row.N}')}")
        if row.repeats > 1:
            print(f"{'':20} runs: runtime {', '.join(f(x) for x in a.ticks_per_s_runs)}; "
                  f"bare {', '.join(f(x) for x in b.ticks_per_s_runs)}")
        for prefix, variants in (("RUNTIME", row.runtime_variants), ("bare", row.variants)):
            for name, v in variants.items():
                print(f"{'':20} {prefix} + {name}: {f(v.ticks_per_s):>8} t/s "
                      f"(p50 {f(v.tick_ms_p50, 2)} ms)")
        for name, s in (("runtime", a), ("baseline", b)):
            if s.stdout_tail or s.errors:
                print(f"{'':20} {name} FAILED: {s.stdout_tail or s.errors}")
    print("  CPU ms per tick per process (user+sys, mid-run window), and cores busy:")
    for row in rows:
        for name, c in (("runtime", row.runtime.cpu), ("baseline", row.baseline.cpu)):
            print(f"   N={row.N:<3} {name:8} " + ("-" if c is None else
                  f"all {f(c.ours_ms_per_tick, 2)} (sys {f(c.ours_sys_fraction, 2)}) | "
                  + ", ".join(f"{k} {v:.3f}" for k, v in c.per_process_ms_per_tick.items())
                  + f" | ours {f(c.cores_busy_ours, 2)}, others {f(c.cores_busy_foreign, 2)} "
                    "cores"))


def _latency_line(name: str, label: str, x: LatencyStats, tps: float | None) -> str:
    return (f"  {name:8} {label:>13} {x.pairs:>6} {f(x.p50_ms, 2):>6} {f(x.p90_ms, 2):>6} "
            f"{f(x.p99_ms, 2):>6} {f(x.max_ms, 2):>6} {f(x.first_of_tick_p50_ms, 2):>12} "
            f"{f(x.first_of_tick_p99_ms, 2):>6}  {f(tps):>9}  {x.over_period}")


def _realtime(r: Report) -> None:
    for rt in r.realtime:
        print(f"\n== 2. realtime N={rt.N}, control {rt.control_rate_hz:g} Hz (period "
              f"{rt.period_ms:g} ms), tick path at SCHED_FIFO {rt.priority or 'off'}: "
              f"state(i,k) -> cmd(i,k) latency (ms) ==\n  method: {rt.method}\n"
              f"  {'':22} {'pairs':>6} {'p50':>6} {'p90':>6} {'p99':>6} {'max':>6} "
              f"{'1st/tick p50':>12} {'p99':>6}  world t/s  late")
        for name, lat, tps in (("runtime", rt.runtime, rt.runtime_world_ticks_per_s),
                               ("baseline", rt.baseline, rt.baseline_world_ticks_per_s)):
            print(_latency_line(name, "router stamps", lat.router, tps))
            print(_latency_line(name, "obs. arrival", lat.arrival, tps))
        for prefix, variants in (("RUNTIME", rt.runtime_variants), ("bare", rt.variants)):
            for name, v in variants.items():
                x = v.router
                print(f"  {prefix} + {name}: p50 {f(x.p50_ms, 2)}, p90 {f(x.p90_ms, 2)}, "
                      f"p99 {f(x.p99_ms, 2)}, max {f(x.max_ms, 2)} ms, late {x.over_period} "
                      "(router stamps)")
        if rt.self_report:
            print(f"  the recorded run's own report: {rt.self_report}")
        print("  host steal over the run (CPU time the host took back): " + ", ".join(
            f"{name} {'n/a' if x is None else f'{100 * x:.2f} %'}"
            for name, x in zip(("runtime", "baseline"), rt.steal, strict=True)))
        _target(r, f"realtime N={rt.N}")


def _density(r: Report) -> None:
    if not r.density:
        return
    print("\n== 3. pose messages received per agent per tick, constant density ==")
    if (first := r.density[0]).neighbourhood is not None:
        s, R_s = first.cell_size, first.R_s
        print(f"  nbrs<R_s: mean peers within R_s; block peers: mean peers in the agent's 3x3 "
              f"block of cells (s = {s:g}), from the run's trajectory; interior ratio "
              f"block/disc = 9 s^2 / (pi R_s^2) = {9 * s**2 / (math.pi * R_s**2):.2f}")
    print(f"{'N':>3} {'N-1':>4} {'nbrs<R_s':>8} {'block peers':>11} | "
          f"{'runtime rx/tick':>15} {'bare rx/tick':>12} | rx/nbrs  rx/(N-1)")
    for row in r.density:
        nb, a = row.neighbourhood, row.received_runtime.received_per_tick_mean
        nbm = None if nb is None else nb.neighbours_mean
        print(f"{row.N:>3} {row.N - 1:>4} {f(nbm, 2):>8} "
              f"{f(None if nb is None else nb.block_peers_mean, 2):>11} | {f(a, 2):>15} "
              f"{f(row.received_baseline.received_per_tick_mean, 2):>12} | "
              f"{f(a / nbm if a and nbm else None, 2):>7}  "
              f"{f(a / (row.N - 1) if a and row.N > 1 else None, 2):>7}")
    _target(r, "density")


def _memory(r: Report) -> None:
    if r.import_memory is not None:
        print("\n== 4b. memory of a fresh interpreter after imports (MB) ==")
        for k, v in r.import_memory.items():
            print(f"  error: {v.error}  {k}" if v.error else
                  f"  RSS {f(v.rss_mb):>6}  USS {f(v.uss_mb):>6}  {k}")
    if r.memory:
        print(f"\n== 4. resident memory per process (MB, sampled mid-run) ==\n  {'run':22} "
              f"{'role':26} {'n':>3} {'RSS':>6} {'RSSmax':>6} {'USS':>6} {'PSS':>6} {'thr':>4}")
        for run, roles in r.memory.items():
            for role, m in roles.items():
                print(f"  {run:22} {role:26} {m.n:>3} {m.rss_mb_mean:6.1f} {m.rss_mb_max:6.1f} "
                      f"{m.uss_mb_mean:6.1f} {m.pss_mb_mean:6.1f} {m.threads:>4}")
        _target(r, "memory")


_ENTRY = re.compile(r"(_run_code|_run_module|<module>|main|cmd_|_run_role|Thread\.|run_agent|"
                    r"run_world|cmd_world|_bootstrap|role_main)")


def _profiled(which: str, p: Profiled | None) -> None:
    for role, err in ({} if p is None else p.errors).items():
        print(f"  {which} {role}: {err}")
    for role, s in ({} if p is None else p.roles).items():
        print(f"  -- {which} {role}: GIL held {f(s.busy_fraction_of_one_core, 2)} of the time "
              f"= {f(s.gil_us_per_tick, 0)} µs/tick; top inclusive (below the entry point) / "
              "self:")
        for name, _, share in [x for x in s.inclusive if not _ENTRY.match(x[0])][:9]:
            print(f"       {share:5.1f}%  {name}")
        print("       self: " + "; ".join(f"{n} {sh}%" for n, _, sh in s.self_[:5]))


def print_report(r: Report) -> None:
    if load := r.machine.get("load_processes"):
        print(f"machine made busy: {load} CPU-bound processes ran throughout (--load)")
    if (m := r.main) is not None:
        print(f"\n== 0. the main job: swarm up {m.config} ({m.steps} ticks), spawn to exit ==\n"
              f"  with its recorder : wall {', '.join(f(w) for w in m.wall_s_recorded)} s -> "
              f"{f(m.ticks_per_s, 0)} ticks/s, {m.log_messages} messages in the log\n"
              f"  with --no-record  : wall {', '.join(f(w) for w in m.wall_s_unrecorded)} s\n"
              f"  recorder overhead : {f(100 * (m.recorder_overhead or 0), 0)} % of the wall "
              f"time; exit codes {m.rc}")
        _target(r, "main")
    if r.micro is not None:
        print("\n== micro: per-call cost in one process (µs) ==")
        for k, v in r.micro.items():
            print(f"  {v:9.2f}  {k}")
    if r.lockstep:
        _lockstep(r, "1. lockstep ticks/s (world/clock, router stamps)", r.lockstep, "lockstep")
    if r.density:
        _lockstep(r, "3b. lockstep ticks/s at the sparse density", r.density, "density")
    _realtime(r)
    _density(r)
    _memory(r)
    if r.sim:
        print("\n== 6. swarm sim robot-steps/s (in-process: the simulation; command: start-up, "
              "file and summary included) ==\n  " + table_of(r.sim).replace("\n", "\n  "))
        _target(r, "sim")
    if (p := r.profile) is not None:
        print(f"\n== 5. profile, N=3 lockstep (py-spy record --nonblocking, active samples) ==\n"
              f"  ticks/s while profiled: runtime {f(p.runtime_ticks_per_s_while_profiled)}, "
              f"baseline {f(p.baseline_ticks_per_s_while_profiled)}\n  method: {p.method}")
        _profiled("runtime", p.runtime)
        _profiled("baseline", p.baseline)
        for which, phases in p.anatomy.items():
            print(f"  -- anatomy, {which} (router stamps, p50 µs):")
            for name, phase in phases.items():
                print(f"       {f(phase.p50_us, 0):>7}  {name}")
    print("\n== targets ==")
    for t in r.targets:
        print(f"  {'MET   ' if t.met else 'MISSED'}  {t.name}: {f(t.value, 2)}"
              + ("" if t.baseline is None else f" (baseline {f(t.baseline, 2)})")
              + (f"; {t.detail}" if t.detail else ""))
