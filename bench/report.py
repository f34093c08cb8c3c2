"""The printed tables and the JSON file of a :class:`~bench.results.Report`.

Every table goes through :func:`table`: its columns are (header, figure, decimals), the
figure a path into the row (attributes, tuple indices, dict keys: ``"1.cpu.ours_ms_per_tick"``)
or a function of it.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from .results import LockstepRow, Profiled, Report, RunSummary
from .sim_speed import speedups
from .targets import over, verdicts

Col = tuple[str, str | Callable[[Any], Any], int]
_ENTRY = re.compile(r"(_run_code|_run_module|<module>|main|cmd_|_run_role|Thread\.|run_agent|"
                    r"run_world|cmd_world|_bootstrap|role_main)")


def write_json(r: Report, path: Path) -> None:
    """The report as JSON at ``path`` (the keys tests/bench/test_keys.py pins)."""
    path.write_text(json.dumps(dataclasses.asdict(r), indent=1, default=str))


def f(v: Any, nd: int = 1) -> str:
    """A figure for a table cell: ``-`` for none, a float to ``nd`` decimals."""
    return "-" if v is None else f"{v:.{nd}f}" if isinstance(v, float) else str(v)


def _get(row: Any, figure: str | Callable[[Any], Any]) -> Any:
    if callable(figure):
        return figure(row)
    for part in figure.split("."):
        row = None if row is None else row[int(part)] if isinstance(row, tuple) else \
            row.get(part) if isinstance(row, dict) else getattr(row, part)
    return row


def table(rows: Sequence[Any], cols: Sequence[Col], title: str = "") -> None:
    """A title, the headers, a line per row (text left, figures right, each column as wide
    as its widest cell)."""
    values = [[_get(row, fig) for _, fig, _ in cols] for row in rows]
    cells = [[f(v, nd) for v, (_, _, nd) in zip(vs, cols, strict=True)] for vs in values]
    widths = [max([len(h)] + [len(c[i]) for c in cells]) for i, (h, _, _) in enumerate(cols)]
    left = [any(isinstance(vs[i], str) for vs in values) for i in range(len(cols))]
    if title:
        print(f"\n== {title} ==")
    for line in [[h for h, _, _ in cols], *cells]:
        print("  " + " ".join(x.ljust(w) if lt else x.rjust(w)
                              for x, w, lt in zip(line, widths, left, strict=True)).rstrip())


def _target(r: Report, where: str) -> None:
    if tgt := verdicts(r.targets, where):
        print(f"  target {tgt}")


def _cpu(s: RunSummary) -> str:
    return "" if s.cpu is None else ", ".join(
        f"{k} {v:.3f}" for k, v in s.cpu.per_process_ms_per_tick.items())


def _lockstep(r: Report, title: str, rows: list[LockstepRow], section: str) -> None:
    table(rows, [("N", "N", 0), ("spacing", "spacing_cm", 0), ("ticks", "steps", 0),
                 ("rep", "repeats", 0), ("runtime t/s", "runtime.ticks_per_s", 1),
                 ("p50 ms", "runtime.tick_ms_p50", 2), ("p99 ms", "runtime.tick_ms_p99", 2),
                 ("bare t/s", "baseline.ticks_per_s", 1), ("p50 ms", "baseline.tick_ms_p50", 2),
                 ("p99 ms", "baseline.tick_ms_p99", 2),
                 ("ratio", "tick_time_ratio_runtime_over_baseline", 2),
                 ("target", lambda x: verdicts(r.targets, f"{section} N={x.N}"), 0)], title)
    for row in rows:
        sides = [("runtime", row.runtime), ("baseline", row.baseline),
                 *((f"RUNTIME + {k}", v) for k, v in row.runtime_variants.items()),
                 *((f"bare + {k}", v) for k, v in row.variants.items())]
        table(sides, [(f"N={row.N}", "0", 0), ("t/s", "1.ticks_per_s", 1),
                      ("p50 ms", "1.tick_ms_p50", 2), ("p99 ms", "1.tick_ms_p99", 2),
                      ("runs t/s", lambda x: ", ".join(f(v) for v in x[1].ticks_per_s_runs), 0),
                      ("wall t/s", "1.wall_ticks_per_s", 1), ("start-up s", "1.startup_s", 2),
                      ("CPU ms/tick", "1.cpu.ours_ms_per_tick", 2),
                      ("sys", "1.cpu.ours_sys_fraction", 2),
                      ("cores ours", "1.cpu.cores_busy_ours", 2),
                      ("others", "1.cpu.cores_busy_foreign", 2),
                      ("CPU ms/tick per process (user+sys, mid-run window)", lambda x: _cpu(x[1]),
                       0)])
        for name, s in sides:
            if s.stdout_tail or s.errors:
                print(f"  {name} FAILED: {s.stdout_tail or s.errors}")


def _realtime(r: Report) -> None:
    for rt in r.realtime:
        rows = [(f"{name} {label}", getattr(lat, which))
                for name, lat in (("runtime", rt.runtime), ("baseline", rt.baseline))
                for label, which in (("router stamps", "router"), ("obs. arrival", "arrival"))]
        rows += [(f"{prefix} + {name} (router stamps)", v.router) for prefix, variants in
                 (("RUNTIME", rt.runtime_variants), ("bare", rt.variants))
                 for name, v in variants.items()]
        table(rows, [("", "0", 0), ("pairs", "1.pairs", 0), ("p50", "1.p50_ms", 2),
                     ("p90", "1.p90_ms", 2), ("p99", "1.p99_ms", 2), ("max", "1.max_ms", 2),
                     ("1st/tick p50", "1.first_of_tick_p50_ms", 2),
                     ("1st/tick p99", "1.first_of_tick_p99_ms", 2), ("late", "1.over_period", 0)],
              f"2. realtime N={rt.N}, control {rt.control_rate_hz:g} Hz (period "
              f"{rt.period_ms:g} ms), tick path at SCHED_FIFO {rt.priority or 'off'}: "
              "state(i,k) -> cmd(i,k) latency (ms)")
        print(f"  world t/s: runtime {f(rt.runtime_world_ticks_per_s)}, baseline "
              f"{f(rt.baseline_world_ticks_per_s)}; method: {rt.method}")
        if rt.self_report:
            print(f"  the recorded run's own report: {rt.self_report}")
        print("  host steal over the run (CPU time the host took back): " + ", ".join(
            f"{name} {'n/a' if x is None else f'{100 * x:.2f} %'}"
            for name, x in zip(("runtime", "baseline"), rt.steal, strict=True)))
        _target(r, f"realtime N={rt.N}")


def _density(r: Report) -> None:
    rx, nbrs = "received_runtime.received_per_tick_mean", "neighbourhood.neighbours_mean"
    table(r.density, [
        ("N", "N", 0), ("N-1", lambda x: x.N - 1, 0), ("nbrs<R_s", nbrs, 2),
        ("block peers", "neighbourhood.block_peers_mean", 2), ("runtime rx/tick", rx, 2),
        ("bare rx/tick", "received_baseline.received_per_tick_mean", 2),
        ("rx/nbrs", lambda x: over(_get(x, rx), _get(x, nbrs)), 2),
        ("rx/(N-1)", lambda x: over(_get(x, rx), x.N - 1), 2)],
        "3. pose messages received per agent per tick, constant density")
    if (first := r.density[0]).neighbourhood is not None:
        s, R_s = first.cell_size, first.R_s
        print(f"  nbrs<R_s: mean peers within R_s; block peers: mean peers in the agent's 3x3 "
              f"block of cells (s = {s:g}), from the run's trajectory; interior ratio "
              f"block/disc = 9 s^2 / (pi R_s^2) = {9 * s**2 / (math.pi * R_s**2):.2f}")
    _target(r, "density")


def _memory(r: Report) -> None:
    if r.import_memory is not None:
        table(list(r.import_memory.items()), [
            ("RSS", "1.rss_mb", 1), ("USS", "1.uss_mb", 1),
            ("imports", lambda x: x[0] + (f"  error: {x[1].error}" if x[1].error else ""), 0)],
            "4b. memory of a fresh interpreter after imports (MB)")
    if r.memory:
        table([(run, role, m) for run, roles in r.memory.items() for role, m in roles.items()],
              [("run", "0", 0), ("role", "1", 0), ("n", "2.n", 0), ("RSS", "2.rss_mb_mean", 1),
               ("RSSmax", "2.rss_mb_max", 1), ("USS", "2.uss_mb_mean", 1),
               ("USSmax", "2.uss_mb_max", 1), ("PSS", "2.pss_mb_mean", 1),
               ("thr", "2.threads", 0)], "4. resident memory per process (MB, sampled mid-run)")
        _target(r, "memory")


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
    """The report's tables on stdout, section by section, with the targets' verdicts."""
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
        table(list(r.micro.items()), [("µs", "1", 2), ("per call", "0", 0)],
              "micro: per-call cost in one process (µs)")
    if r.lockstep:
        _lockstep(r, "1. lockstep ticks/s (world/clock, router stamps)", r.lockstep, "lockstep")
    if r.density:
        _lockstep(r, "3b. lockstep ticks/s at the sparse density", r.density, "density")
    _realtime(r)
    if r.density:
        _density(r)
    _memory(r)
    if r.sim:
        table(r.sim, [("N", "n", 0), ("path", "path", 0), ("backend", "backend", 0),
                      ("ticks", "ticks", 0), ("in-proc sim s", "inproc_sim_s", 3),
                      ("steps/s", "inproc_rate", 0), ("command s", "command_s", 2),
                      ("steps/s", "command_rate", 0), ("sim part s", "command_sim_s", 2),
                      ("load s", "phases_s.load", 2), ("save s", "phases_s.save", 2),
                      ("summary s", "phases_s.summarize", 2)],
              "6. swarm sim robot-steps/s (in-process: the simulation; command: start-up, file "
              "and summary included)")
        print("".join(f"  {line}\n" for line in speedups(r.sim)), end="")
        _target(r, "sim")
    if (p := r.profile) is not None:
        print(f"\n== 5. profile, N=3 lockstep (py-spy record --nonblocking, active samples) ==\n"
              f"  ticks/s while profiled: runtime {f(p.runtime_ticks_per_s_while_profiled)}, "
              f"baseline {f(p.baseline_ticks_per_s_while_profiled)}\n  method: {p.method}")
        _profiled("runtime", p.runtime)
        _profiled("baseline", p.baseline)
        for at in p.more_sizes:
            print(f"\n== 5. profile, N={at.n} lockstep ==\n  ticks/s while profiled: runtime "
                  f"{f(at.runtime_ticks_per_s_while_profiled)}, baseline "
                  f"{f(at.baseline_ticks_per_s_while_profiled)}")
            _profiled("runtime", at.runtime)
            _profiled("baseline", at.baseline)
        for which, phases in p.anatomy.items():
            table(list(phases.items()), [("p50 µs", "1.p50_us", 0), ("mean µs", "1.mean_us", 0),
                                         (f"anatomy, {which} (router stamps)", "0", 0)])
    table(r.targets, [("", lambda t: "MET" if t.met else "MISSED", 0), ("target", "name", 0),
                      ("value", "value", 2), ("baseline", "baseline", 2), ("", "detail", 0)],
          "targets")
    c = r.code
    print(f"\ncode: {c['commit']}..{c.get('commit_at_end', '?')}" + (
        f" + uncommitted {c['uncommitted_runtime_changes']}"
        if c["uncommitted_runtime_changes"] else ""))
