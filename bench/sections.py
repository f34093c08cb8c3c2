"""The sections, in order (:data:`SECTIONS`): each fills its part of the report from the
command line's arguments. Those that start runs run one config by ``swarm up`` and by the
bare baseline, then by their variants (each a :class:`~bench.harness.Side`), through the one
harness."""

from __future__ import annotations

import argparse
import dataclasses
import re
import statistics
import subprocess
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from swarm.config.model import load_config

from . import measure
from .bare import LOWLATENCY
from .harness import ROOT, SWARM, BenchConfig, Quiet, RunResult, Side, run, write_config
from .measure import Topic
from .micro import import_memory, micro
from .pyspy import PySpyProfiler, per_tick
from .results import (
    Latency,
    LockstepRow,
    MainJobResult,
    ProfiledAt,
    ProfileResult,
    RealtimeResult,
    Report,
    RunSummary,
)
from .sim_speed import measure as sim_speed

UP = Side()
BASELINE = Side(bare=True, flags=("--listen",))
"""The baseline's topology: the world's session is the router, as the world's is in a
one-host ``swarm up`` (the best topology measured: one hop for the states and commands)."""
PEERS = "agents as peers (poses agent to agent)"
"""The variant that keeps the pattern's messages and only changes who carries them: the
tick-time targets are measured against it too (:mod:`bench.targets`)."""


def _bare(*flags: str) -> Side:
    return Side(bare=True, flags=(*BASELINE.flags, *flags))


OWN_ROUTER = "router of its own (swarm up before)"
BARE_PRIORITY = "at the runtime's SCHED_FIFO priority (--priority)"
LOCKSTEP_RUNTIME: Mapping[str, Side] = {
    "lowlatency transport ([zenoh] table)": Side(config={"zenoh_table": LOWLATENCY}),
    "router of its own (swarm router, as across hosts)": Side(own_router=True)}
VARIANTS: Mapping[str, Side] = {
    OWN_ROUTER: Side(bare=True), "direct callbacks": _bare("--direct"), PEERS: _bare("--peers"),
    "world publishes poses": _bare("--world-poses"),
    "world poses, 1 msg per cell": _bare("--world-batches"),
    "express publishers": _bare("--express"), "lowlatency transport": _bare("--lowlatency"),
    "lowlatency + cell batches": _bare("--lowlatency", "--world-batches")}
"""The baseline's variants (``bench.bare``'s flags): what each suggested change would buy."""
REALTIME_RUNTIME: Mapping[str, Side] = {
    "normal scheduling ([realtime] priority = 0)": Side(config={"realtime": {"priority": 0}}),
    **LOCKSTEP_RUNTIME,
    "--insecure (no credentials, no access rules)": Side(flags=("--insecure",)),
    "its recorder (swarm up's default: the MCAP log and its timing)": Side(record=True)}
REALTIME_VARIANTS: Mapping[str, Side] = {
    "staggered control ticks": _bare("--stagger"), OWN_ROUTER: Side(bare=True),
    "lowlatency transport": _bare("--lowlatency"),
    "staggered + lowlatency": _bare("--stagger", "--lowlatency")}
PROFILE_FROM_TICK = 300
"""Profiling starts at this tick (past start-up and the first topology switches)."""


@dataclass(frozen=True)
class Context:
    """Where the runs write (configs, run directories, py-spy files), the quiet wait and the
    progress lines."""

    work: Path
    results: Path
    quiet: Quiet
    progress: Callable[[str], None] = print

    def run(self, bc: BenchConfig, side: Side, tag: str, topics: Sequence[Topic] = (),
            **kw: Any) -> RunResult:
        """One measured run of ``bc`` by ``side``, in its own work directory ``tag``."""
        return run(bc, side, self.work / tag, topics, quiet=self.quiet, **kw)


def _summary(runs: Sequence[RunResult], bare: bool) -> RunSummary:
    """The median run's figures (by ticks/s), with every run's rate."""
    ok = sorted((r for r in runs if r.clock.ticks_per_s), key=lambda r: r.clock.ticks_per_s or 0)
    rep = ok[(len(ok) - 1) // 2] if ok else runs[0]
    s = dataclasses.replace(rep.clock, ticks_per_s_runs=[r.clock.ticks_per_s for r in runs],
                            cpu=rep.cpu, cores_busy_foreign_runs=[
                                None if r.cpu is None else r.cpu.cores_busy_foreign for r in runs])
    if bare:
        s.timed_out = any(r.timed_out for r in runs)
        s.errors = [x for r in runs for x in r.results if "error" in x][:3]
    else:
        s.wall_ticks_per_s, s.startup_s = rep.wall_ticks_per_s, runs[0].startup_s
        s.events, s.rc = _line(runs[0], "events:"), [r.rc for r in runs]
        s.stdout_tail = next((r.stdout[-8:] for r in runs if r.rc != 0), [])
    return s


def _line(r: RunResult, prefix: str) -> str:
    """The first line swarm up printed that starts with ``prefix`` ("" if none)."""
    return next((x for x in r.stdout if x.startswith(prefix)), "")


def _replay(r: RunResult, steps: int, dest: Path) -> Path | None:
    """The poses of a swarm up run, for the bare world to publish (None: it left none)."""
    t = r.trajectory
    return measure.trajectory_replay(t, steps, dest) if t is not None and t.exists() else None


def lockstep_pair(ctx: Context, n: int, spacing: float, duration: float, seed: int, tag: str,
                  *, mem: bool = True, repeats: int = 1, variants: Sequence[str] = ()
                  ) -> LockstepRow:
    """``swarm up`` and the baseline replaying its trajectory, interleaved ``repeats`` times
    (the median's figures); then, with ``variants``, the runtime's and those of the baseline."""
    tag = f"{tag}_n{n}"
    bc = write_config(ctx.work / f"{tag}.toml", n, spacing=spacing, duration=duration, seed=seed)
    steps, ups, bares = bc.plan.steps, list[RunResult](), list[RunResult]()
    replay: Path | None = None
    for rep in range(repeats):
        mem_at = 0.5 if mem and rep == 0 else None
        ups.append(ctx.run(bc, UP, f"{tag}_up{rep}", (Topic.STATUS,), mem_at=mem_at))
        replay = replay or _replay(ups[-1], steps, ctx.work / f"{tag}_poses.json")
        bares.append(ctx.run(bc, BASELINE, f"{tag}_bare{rep}", mem_at=mem_at, replay=replay))
    up, bare = ups[0], bares[0]
    row = LockstepRow(
        N=n, spacing_cm=spacing, steps=steps, duration_s=duration, repeats=repeats,
        R_s=bc.plan.R_s, cell_size=bc.plan.cell_size, runtime=_summary(ups, False),
        baseline=_summary(bares, True), tick_time_ratio_runtime_over_baseline=None,
        memory_runtime=up.memory, memory_baseline=bare.memory,
        received_runtime=measure.received_runtime(up.heard[Topic.STATUS]),
        received_baseline=measure.received_bare(bare.results), neighbourhood=None)
    a, b = row.runtime.ticks_per_s, row.baseline.ticks_per_s
    row.tick_time_ratio_runtime_over_baseline = (b / a) if a and b else None
    try:
        assert up.trajectory is not None
        row.neighbourhood = measure.neighbourhood(up.trajectory, steps, bc.plan.R_s,
                                                  bc.plan.cell_size)
    except (OSError, KeyError, ValueError) as err:
        row.neighbourhood_error = str(err)
    for i, (name, side) in enumerate(LOCKSTEP_RUNTIME.items() if variants else ()):
        row.runtime_variants[name] = _summary([ctx.run(bc, side, f"{tag}_up_v{i}")], False)
    for i, name in enumerate(variants):
        row.variants[name] = _summary([ctx.run(bc, VARIANTS[name], f"{tag}_bare_v{i}",
                                               replay=replay)], True)
    return row


def realtime_pair(ctx: Context, n: int, spacing: float, duration: float, seed: int,
                  timeout: float = 200) -> RealtimeResult:
    """state(i, k) -> cmd(i, k) latency of ``swarm up`` in realtime mode and of the baseline,
    each with its variants (among them the runtime at normal scheduling: what the tick path's
    ``[realtime] priority`` buys; the baseline at that priority: what is left of the
    runtime's own cost)."""
    bc = write_config(ctx.work / f"rt_n{n}.toml", n, spacing=spacing, duration=duration,
                      seed=seed, realtime={"control_rate": 50.0})
    rt = bc.cfg.realtime
    period_ms = 1e3 / rt.control_rate / rt.time_scale

    def lat(side: Side, tag: str, mem_at: float | None = None) -> tuple[Latency, RunResult]:
        r = ctx.run(bc, side, f"rt_n{n}_{tag}", (Topic.STATE, Topic.CMD), timeout=timeout,
                    mem_at=mem_at)
        return measure.latency(r.heard[Topic.STATE], r.heard[Topic.CMD], 10,
                       int(0.95 * bc.plan.steps), period_ms), r

    # memory at 97 % (reading smaps takes the observer's GIL), after the ticks that count
    (up_lat, up), (bare_lat, bare) = lat(UP, "up", 0.97), lat(BASELINE, "bare", 0.97)
    runtime = {name: lat(side, f"up_v{i}")
               for i, (name, side) in enumerate(REALTIME_RUNTIME.items())}
    bare_sides = {**REALTIME_VARIANTS, BARE_PRIORITY: _bare("--priority", str(rt.priority))}
    recorded = runtime[next(k for k, s in REALTIME_RUNTIME.items() if s.record)][1]
    return RealtimeResult(
        N=n, control_rate_hz=rt.control_rate, dt=bc.plan.dt, duration_s=duration,
        period_ms=period_ms, priority=rt.priority,
        method="observer client session on the run's router (the world's session, in "
               "both) hears robot/*/state and robot/*/cmd; latency = router stamp of "
               "cmd(i,k) - router stamp of state(i,k) (Zenoh routers HLC-stamp what they "
               "route), i.e. state published by the world to cmd arrived at the world: "
               "world->agent delivery + agent + agent->world. Bias: low by the world's "
               "callback; no observer jitter. 'arrival' figures: same pairs timed at the "
               "observer's callbacks",
        runtime=up_lat, baseline=bare_lat, runtime_world_ticks_per_s=up.clock.ticks_per_s,
        baseline_world_ticks_per_s=bare.clock.ticks_per_s, runtime_events=_line(up, "events:"),
        runtime_rc=up.rc, memory_runtime=up.memory, memory_baseline=bare.memory,
        runtime_variants={name: v[0] for name, v in runtime.items()},
        variants={name: lat(side, f"bare_v{i}")[0]
                  for i, (name, side) in enumerate(bare_sides.items())},
        steal=(up.steal, bare.steal),
        self_report=_line(recorded, "realtime timing:") or "(swarm up printed no timing)")


def main_job(ctx: Context, config: Path, steps: int, repeats: int,
             timeout: float = 600) -> MainJobResult:
    """``swarm up CONFIG`` with its recorder and with ``--no-record``, in turn, ``repeats``
    times: the wall time from spawn to exit (start-up, the run, the summary)."""
    walls: dict[bool, list[float]] = {True: [], False: []}
    rcs: list[int] = []
    messages = None
    for rep in range(repeats):
        for record in (True, False):
            out = ctx.work / f"main_{rep}_{'rec' if record else 'norec'}"
            ctx.quiet.wait()
            t0 = time.perf_counter()
            done = subprocess.run([SWARM, "up", str(config), "--out", str(out), "--no-progress",
                                   *([] if record else ["--no-record"])],
                                  capture_output=True, text=True, timeout=timeout)
            walls[record].append(time.perf_counter() - t0)
            rcs.append(done.returncode)
            if record:
                found = re.findall(r"recorder: wrote (\d+) messages", (
                    out / "roles" / "recorder.log").read_text(errors="replace"))
                messages = int(found[-1]) if found else None
    rec, norec = statistics.median(walls[True]), statistics.median(walls[False])
    return MainJobResult(config=str(config), steps=steps, wall_s_recorded=walls[True],
                         wall_s_unrecorded=walls[False], rc=rcs, log_messages=messages,
                         ticks_per_s=steps / rec, recorder_overhead=(rec - norec) / rec)


PROFILE_SIZES = (3, 12)
"""The lockstep sizes the profile section records (the first with the tick anatomy)."""


def _profiled_at(ctx: Context, n: int, seconds: float, seed: int) -> ProfiledAt:
    """py-spy --gil on the world, the lowest-id agent and the launcher of an N-robot run and
    of the bare baseline's, each run stopped after."""
    # 300 s: long enough never to end first (the run is stopped)
    bc = write_config(ctx.work / f"prof_n{n}.toml", n, spacing=200, duration=300.0, seed=seed)
    prof = {}
    for name, side in (("runtime", UP), ("baseline", BASELINE)):
        label = name if n == PROFILE_SIZES[0] else f"{name}_n{n}"
        r = prof[name] = ctx.run(bc, side, f"prof_{label}", timeout=seconds + 60, cpu=False,
                                 profile=(PROFILE_FROM_TICK / bc.plan.steps,
                                          PySpyProfiler(seconds, ctx.results, label)))
        if r.profile is not None:
            per_tick(r.profile, r.clock.ticks_per_s)
    return ProfiledAt(n=n, runtime=prof["runtime"].profile, baseline=prof["baseline"].profile,
                      runtime_ticks_per_s_while_profiled=prof["runtime"].clock.ticks_per_s,
                      baseline_ticks_per_s_while_profiled=prof["baseline"].clock.ticks_per_s)


def profile_section(ctx: Context, seconds: float, seed: int,
                    anatomy_duration: float = 3.0) -> ProfileResult:
    """py-spy --gil on the world, agent 1 and the launcher of lockstep runs at each of
    :data:`PROFILE_SIZES` beside the bare baseline's; and the tick anatomy of N = 3 runs,
    heard whole."""
    first, *more = (_profiled_at(ctx, n, seconds, seed) for n in PROFILE_SIZES)
    out = ProfileResult(
        method=f"py-spy record --nonblocking --gil -r 250, {seconds:g} s, world + agent 1 + "
               f"launcher at once, from tick ~{PROFILE_FROM_TICK}; "
               "busy = samples holding the GIL / (s x rate)",
        runtime=first.runtime, baseline=first.baseline,
        runtime_ticks_per_s_while_profiled=first.runtime_ticks_per_s_while_profiled,
        baseline_ticks_per_s_while_profiled=first.baseline_ticks_per_s_while_profiled,
        more_sizes=more)
    # the tick anatomy: an observer that hears every message of the tick
    topics = (Topic.STATE, Topic.POSE, Topic.CMD)
    bc = write_config(ctx.work / "anat_n3.toml", 3, spacing=200, duration=anatomy_duration,
                      seed=seed)
    up = ctx.run(bc, UP, "anat_up", topics, timeout=300, cpu=False)
    out.anatomy["runtime"] = measure.anatomy(up.heard, bc.plan.steps)
    replay = _replay(up, bc.plan.steps, ctx.work / "anat_poses.json")
    for name, side in (("baseline", BASELINE),
                       ("baseline, direct callbacks", VARIANTS["direct callbacks"])):
        r = ctx.run(bc, side, f"anat_{name}", topics, timeout=300, cpu=False, replay=replay)
        out.anatomy[name] = measure.anatomy(r.heard, bc.plan.steps)
    return out


def _sizes(text: str) -> list[int]:
    return [int(x) for x in text.split(",") if x.strip()]


def _duration(a: argparse.Namespace, n: int) -> float:
    """Simulated seconds of a lockstep run: enough ticks for a steady rate, bounded wall
    time on 2 cores."""
    return ({3: 3.0, 12: 2.0} if a.quick else {3: 10.0, 12: 5.0, 25: 3.0, 50: 2.0}).get(n, 1.0)


def _memory_of(r: Report, run: str, pair: LockstepRow | RealtimeResult) -> None:
    r.memory[run], r.memory[f"{run} baseline"] = pair.memory_runtime, pair.memory_baseline


def _file(ctx: Context, r: Report, section: str, pair: LockstepRow | RealtimeResult,
          said: str) -> None:
    """A pair into its section and its memory into the memory section; a progress line."""
    getattr(r, section).append(pair)
    _memory_of(r, f"{section} N={pair.N}", pair)
    ctx.progress(f"{section} N={pair.N}: {said}")


def _main(a: argparse.Namespace, ctx: Context, r: Report) -> None:
    config = ROOT / "configs" / "two_leaders.toml"
    r.main = m = main_job(ctx, config, load_config(config).steps, 1 if a.quick else 2)
    ctx.progress(f"main job: {m.ticks_per_s or 0:.0f} ticks/s with its recorder, "
                 f"recorder {100 * (m.recorder_overhead or 0):.0f} % of the wall time")


def _micro(a: argparse.Namespace, ctx: Context, r: Report) -> None:
    ctx.quiet.wait()
    r.micro = micro(ctx.work)


def _lockstep(a: argparse.Namespace, ctx: Context, r: Report) -> None:
    for n in _sizes(a.sizes):
        variants = tuple(VARIANTS) if not a.quick or n <= 3 else (next(iter(VARIANTS)),)
        row = lockstep_pair(ctx, n, a.spacing, _duration(a, n), a.seed + n, "ls",
                            repeats=1 if a.quick else {3: 3, 12: 2}.get(n, 1), variants=variants)
        _file(ctx, r, "lockstep", row, f"runtime {row.runtime.ticks_per_s or 0:.1f} t/s, "
                                       f"baseline {row.baseline.ticks_per_s or 0:.1f} t/s")


def _realtime(a: argparse.Namespace, ctx: Context, r: Report) -> None:
    for n in _sizes(a.rt_sizes):
        rt = realtime_pair(ctx, n, a.spacing, 4.0 if a.quick else 10.0, a.seed + n)
        _file(ctx, r, "realtime", rt, f"p99 {rt.runtime.router.p99_ms or 0:.2f} ms, "
                                      f"baseline {rt.baseline.router.p99_ms or 0:.2f} ms")


def _density(a: argparse.Namespace, ctx: Context, r: Report) -> None:
    for n in _sizes(a.density_sizes):
        row = lockstep_pair(ctx, n, a.density_spacing, _duration(a, n), a.seed + 100 + n,
                            "dens", mem=False)
        r.density.append(row)
        nb, rx = row.neighbourhood, row.received_runtime.received_per_tick_mean
        ctx.progress(f"density N={n}: rx/tick {rx or 0:.2f}, nbrs "
                     f"{nb.neighbours_mean if nb else 0:.2f}")


def _memory(a: argparse.Namespace, ctx: Context, r: Report) -> None:
    r.import_memory = import_memory()
    if not r.memory:  # no run sampled it: one N = 12 lockstep pair does
        _memory_of(r, "lockstep N=12", lockstep_pair(ctx, 12, a.spacing, _duration(a, 12),
                                                     a.seed + 12, "mem"))


def _sim(a: argparse.Namespace, ctx: Context, r: Report) -> None:
    ctx.quiet.wait()  # in-process: the best of 2 or 3, so numba's first load is not timed
    r.sim = sim_speed(_sizes(a.sim_sizes), repeat=2 if a.quick else 3, machine=r.machine)


def _profile(a: argparse.Namespace, ctx: Context, r: Report) -> None:
    r.profile = profile_section(ctx, 4 if a.quick else 8, a.seed)


SECTIONS: dict[str, Callable[[argparse.Namespace, Context, Report], None]] = {
    "main": _main, "micro": _micro, "lockstep": _lockstep, "realtime": _realtime,
    "density": _density, "memory": _memory, "sim": _sim, "profile": _profile}
"""Every section, in the order they run: **main** (``swarm up configs/two_leaders.toml`` as a
user runs it, with its recorder and with ``--no-record``, spawn to exit), **micro** (per-call
costs), **lockstep** (ticks/s at N = 3, 12, 50 with CPU per tick per role, beside the
baseline, and the variants), **realtime** (N = 12 and 3 at 50 Hz: state -> cmd latency beside
the baseline's, idle or with ``--load N``), **density** (N = 3 .. 50 at 400 cm: pose messages
received per agent per tick against the neighbourhood), **memory** (every process by role,
mid-run; a fresh interpreter per import set), **sim** (``swarm sim`` robot-steps/s, in-process
and as the whole command) and **profile** (py-spy, when installed, and the tick anatomy)."""
