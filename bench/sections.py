"""The sections of the benchmark, each a set of runs of ``swarm up`` beside the baseline.

- **lockstep** (:func:`lockstep_pair`) — ticks/s at N robots: ``swarm up`` and the bare
  baseline replaying the runtime run's trajectory (so the same peers are heard), interleaved
  ``repeats`` times, median; CPU per tick per role and thread group from /proc between 15 %
  and 85 % of the run; memory mid-run; pose messages received per agent per tick beside
  the run's neighbourhood. Variants of the baseline measure what a suggested change buys
  (:data:`VARIANTS`), and one variant of the runtime itself: Zenoh's lowlatency transport
  via the config's ``[zenoh]`` table. The **density** section is the same pair at a
  constant, sparser spacing.
- **realtime** (:func:`realtime_pair`) — ``mode = "realtime"``: the observer hears
  ``robot/*/state`` and ``robot/*/cmd`` and pairs state(i, k) with cmd(i, k); latency =
  router stamp of the cmd - router stamp of the state.
- **profile** (:func:`profile_section`) — an N = 3 lockstep run with py-spy on the world,
  agent 1 and the launcher at once, then stopped; the same for the baseline; plus a "tick
  anatomy" run whose observer also hears state, pose and cmd.
"""

from __future__ import annotations

import re
import statistics
import subprocess
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

from .analysis import (
    anatomy,
    neighbourhood,
    received_bare,
    received_runtime,
    trajectory_replay,
)
from .harness import (
    LOWLATENCY,
    SWARM,
    BenchConfig,
    Hooks,
    Quiet,
    RunResult,
    run_bare,
    run_swarm_up,
    write_config,
)
from .measure import Latency, Topic, latency, memory_by_role
from .pyspy import PySpyProfiler
from .results import LockstepRow, MainJobResult, ProfileResult, RealtimeResult, RunSummary

__all__ = ["PEERS", "VARIANTS", "Context", "lockstep_pair", "main_job", "profile_section",
           "realtime_pair"]

BASELINE: tuple[str, ...] = ("--listen",)
"""The baseline's topology (``bench.bare`` flags): the world's session is the router, as the
world's is in a one-host ``swarm up`` — the best topology measured (one hop for the states
and the commands)."""

PEERS = "agents as peers (poses agent to agent)"
"""The one variant that keeps the pattern's messages and only changes who carries them: the
tick-time targets are measured against it too (:mod:`bench.targets`)."""

VARIANTS: Mapping[str, tuple[str, ...]] = MappingProxyType({
    "router of its own (swarm up before)": (),
    "direct callbacks": (*BASELINE, "--direct"),
    PEERS: (*BASELINE, "--peers"),
    "world publishes poses": (*BASELINE, "--world-poses"),
    "world poses, 1 msg per cell": (*BASELINE, "--world-batches"),
    "express publishers": (*BASELINE, "--express"),
    "lowlatency transport": (*BASELINE, "--lowlatency"),
    "lowlatency + cell batches": (*BASELINE, "--lowlatency", "--world-batches"),
})
"""Baseline variants (all of ``bench.bare``'s flags): what each suggested change would buy."""

REALTIME_VARIANTS: Mapping[str, tuple[str, ...]] = MappingProxyType({
    "staggered control ticks": (*BASELINE, "--stagger"),
    "router of its own (swarm up before)": (),
    "lowlatency transport": (*BASELINE, "--lowlatency"),
    "staggered + lowlatency": (*BASELINE, "--stagger", "--lowlatency"),
})

RUNTIME_LOWLATENCY = "lowlatency transport ([zenoh] table)"
RUNTIME_OWN_ROUTER = "router of its own (swarm router, as across hosts)"
RUNTIME_INSECURE = "--insecure (no credentials, no access rules)"
RUNTIME_NORMAL = "normal scheduling ([realtime] priority = 0)"
RUNTIME_RECORDED = "its recorder (swarm up's default: the MCAP log and its timing)"
BARE_PRIORITY = "at the runtime's SCHED_FIFO priority (--priority)"


@dataclass(frozen=True)
class Context:
    """Where the runs write (configs, run directories, py-spy files), and the quiet wait."""

    work: Path
    results: Path
    quiet: Quiet


def _median_run(runs: Sequence[RunResult]) -> RunResult:
    ok = sorted((r for r in runs if r.clock.ticks_per_s), key=lambda r: r.clock.ticks_per_s or 0)
    return ok[(len(ok) - 1) // 2] if ok else runs[0]


def _summary(runs: Sequence[RunResult]) -> RunSummary:
    rep = _median_run(runs)
    c = rep.clock
    return RunSummary(
        ticks_per_s=c.ticks_per_s, ticks_per_s_runs=[r.clock.ticks_per_s for r in runs],
        tick_ms_p50=c.tick_ms_p50, tick_ms_p99=c.tick_ms_p99, ticks_seen=c.ticks_seen,
        stamp=c.stamp, cpu=rep.cpu,
        cores_busy_foreign_runs=[None if r.cpu is None else r.cpu.cores_busy_foreign
                                 for r in runs])


def _runtime_summary(runs: Sequence[RunResult]) -> RunSummary:
    s = _summary(runs)
    s.wall_ticks_per_s = _median_run(runs).wall_ticks_per_s
    s.startup_s, s.events = runs[0].startup_s, runs[0].events
    s.rc = [r.rc for r in runs]
    failed = next((r for r in runs if r.rc != 0), None)
    if failed is not None:
        s.stdout_tail = failed.stdout[-8:]
    return s


def _baseline_summary(runs: Sequence[RunResult]) -> RunSummary:
    s = _summary(runs)
    s.timed_out = any(r.timed_out for r in runs)
    s.errors = [x for r in runs for x in r.results if "error" in x][:3]
    return s


def lockstep_pair(ctx: Context, n: int, spacing: float, duration: float, seed: int, tag: str,
                  *, mem: bool = True, timeout: float = 400, repeats: int = 1,
                  variants: Sequence[str] = ()) -> LockstepRow:
    """``swarm up`` and the bare baseline, interleaved ``repeats`` times; median ticks/s."""
    bc = write_config(ctx.work / f"{tag}_n{n}.toml", n, spacing=spacing, duration=duration,
                      seed=seed)
    rts: list[RunResult] = []
    bares: list[RunResult] = []
    replay: Path | None = None
    for rep in range(repeats):
        m = 0.5 if (mem and rep == 0) else None
        rt = run_swarm_up(bc, ctx.work / f"{tag}_n{n}_up{rep}", {Topic.STATUS}, Hooks(m),
                          timeout, ctx.quiet)
        rts.append(rt)
        if replay is None and rt.trajectory is not None and rt.trajectory.exists():
            replay = trajectory_replay(rt.trajectory, bc.steps, ctx.work / f"{tag}_n{n}_poses.json")
        bares.append(run_bare(bc, replay, (), Hooks(m), timeout, ctx.quiet, BASELINE))
    rt, bare = rts[0], bares[0]
    row = LockstepRow(
        N=n, spacing_cm=spacing, steps=bc.steps, duration_s=duration, repeats=repeats,
        R_s=bc.R_s, cell_size=bc.cell_size,
        runtime=_runtime_summary(rts), baseline=_baseline_summary(bares),
        tick_time_ratio_runtime_over_baseline=None,
        memory_runtime=memory_by_role(rt.memory), memory_baseline=memory_by_role(bare.memory),
        received_runtime=received_runtime(rt.heard[Topic.STATUS]),
        received_baseline=received_bare(bare.results), neighbourhood=None)
    a, b = row.runtime.ticks_per_s, row.baseline.ticks_per_s
    row.tick_time_ratio_runtime_over_baseline = (b / a) if a and b else None
    try:
        assert rt.trajectory is not None
        row.neighbourhood = neighbourhood(rt.trajectory, bc.steps, bc.R_s, bc.cell_size)
    except (OSError, KeyError, ValueError) as err:
        row.neighbourhood_error = str(err)
    if variants:
        # The one variant of the runtime itself: the same config plus a [zenoh] table.
        bc_ll = write_config(ctx.work / f"{tag}_n{n}_lowlatency.toml", n, spacing=spacing,
                             duration=duration, seed=seed, zenoh_table=LOWLATENCY)
        v = run_swarm_up(bc_ll, ctx.work / f"{tag}_n{n}_up_ll", (), Hooks(None), timeout,
                         ctx.quiet, LOWLATENCY)
        row.runtime_variants[RUNTIME_LOWLATENCY] = _runtime_summary([v])
        v = run_swarm_up(bc, ctx.work / f"{tag}_n{n}_up_router", (), Hooks(None), timeout,
                         ctx.quiet, router_of_its_own=True)
        row.runtime_variants[RUNTIME_OWN_ROUTER] = _runtime_summary([v])
        for name in variants:
            vb = run_bare(bc, replay, (), Hooks(None), timeout, ctx.quiet, VARIANTS[name])
            row.variants[name] = _baseline_summary([vb])
    return row


def realtime_pair(ctx: Context, n: int, spacing: float, duration: float, seed: int,
                  timeout: float = 200) -> RealtimeResult:
    """state(i, k) -> cmd(i, k) latency of ``swarm up`` in realtime mode, and of the baseline,
    each with its variants (the runtime at normal scheduling among them: what the tick path's
    ``[realtime] priority`` buys; the baseline at that priority: what is left of the
    runtime's own cost)."""
    rtc = {"control_rate": 50.0}
    bc = write_config(ctx.work / f"rt_n{n}.toml", n, spacing=spacing, duration=duration,
                      seed=seed, realtime=rtc)
    priority = bc.cfg.realtime.priority
    period_ms = 1e3 / bc.cfg.realtime.control_rate / bc.cfg.realtime.time_scale
    topics = (Topic.STATE, Topic.CMD)
    lo, hi = 10, int(0.95 * bc.steps)

    def lat(run: RunResult) -> Latency:
        return latency(run.heard[Topic.STATE], run.heard[Topic.CMD], lo, hi, period_ms)

    # Memory is sampled at 97 % (reading smaps takes the observer's GIL), after the ticks
    # whose latency counts.
    rt = run_swarm_up(bc, ctx.work / f"rt_n{n}_up", topics, Hooks(0.97), timeout, ctx.quiet)
    bare = run_bare(bc, None, topics, Hooks(0.97), timeout, ctx.quiet, BASELINE)

    def up(c: BenchConfig, tag: str, overrides: dict[str, Any] | None = None, *,
           router_of_its_own: bool = False, insecure: bool = False) -> Latency:
        return lat(run_swarm_up(c, ctx.work / f"rt_n{n}_up_{tag}", topics, Hooks(None),
                                timeout, ctx.quiet, overrides,
                                router_of_its_own=router_of_its_own, insecure=insecure))

    recorded = run_swarm_up(bc, ctx.work / f"rt_n{n}_up_recorded", topics, Hooks(None),
                            timeout, ctx.quiet, record=True)

    def config(tag: str, **kw: Any) -> BenchConfig:
        return write_config(ctx.work / f"rt_n{n}_{tag}.toml", n, spacing=spacing,
                            duration=duration, seed=seed, **kw)

    runtime_variants = {
        RUNTIME_NORMAL: up(config("normal", realtime=rtc | {"priority": 0}), "normal"),
        RUNTIME_LOWLATENCY: up(config("lowlatency", realtime=rtc, zenoh_table=LOWLATENCY),
                               "ll", LOWLATENCY),
        RUNTIME_OWN_ROUTER: up(bc, "router", router_of_its_own=True),
        RUNTIME_INSECURE: up(bc, "insecure", insecure=True),
        RUNTIME_RECORDED: lat(recorded)}
    variants = {name: lat(run_bare(bc, None, topics, Hooks(None), timeout, ctx.quiet, flags))
                for name, flags in {**REALTIME_VARIANTS,
                                    BARE_PRIORITY: (*BASELINE, "--priority", str(priority))
                                    }.items()}
    return RealtimeResult(
        N=n, control_rate_hz=bc.cfg.realtime.control_rate, dt=bc.dt, duration_s=duration,
        period_ms=period_ms, priority=priority,
        method="observer client session on the run's router (the world's session, in "
               "both) hears robot/*/state and robot/*/cmd; latency = router stamp of "
               "cmd(i,k) - router stamp of state(i,k) (Zenoh routers HLC-stamp what they "
               "route), i.e. state published by the world to cmd arrived at the world: "
               "world->agent delivery + agent + agent->world. Bias: low by the world's "
               "callback; no observer jitter. 'arrival' figures: same pairs timed at the "
               "observer's callbacks",
        runtime=lat(rt), baseline=lat(bare),
        runtime_world_ticks_per_s=rt.clock.ticks_per_s,
        baseline_world_ticks_per_s=bare.clock.ticks_per_s,
        runtime_events=rt.events, runtime_rc=rt.rc,
        memory_runtime=memory_by_role(rt.memory), memory_baseline=memory_by_role(bare.memory),
        runtime_variants=runtime_variants, variants=variants, steal=(rt.steal, bare.steal),
        self_report=next((x for x in recorded.stdout if x.startswith("realtime timing:")),
                         "(swarm up printed no timing)"))


_WROTE = re.compile(r"recorder: wrote (\d+) messages")


def main_job(ctx: Context, config: Path, steps: int, repeats: int,
             timeout: float = 600) -> MainJobResult:
    """``swarm up CONFIG`` with its recorder and with ``--no-record``, in turn, ``repeats``
    times; wall time from spawn to exit (start-up, the run, the summary)."""
    walls: dict[bool, list[float]] = {True: [], False: []}
    rcs: list[int] = []
    messages = None
    for rep in range(repeats):
        for record in (True, False):
            out = ctx.work / f"main_{rep}_{'rec' if record else 'norec'}"
            cmd = [SWARM, "up", str(config), "--out", str(out), "--no-progress",
                   *([] if record else ["--no-record"])]
            ctx.quiet.wait()
            t0 = time.perf_counter()
            done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
            walls[record].append(time.perf_counter() - t0)
            rcs.append(done.returncode)
            if record:
                log = (out / "roles" / "recorder.log").read_text(errors="replace")
                found = _WROTE.findall(log)
                messages = int(found[-1]) if found else None
    rec, norec = statistics.median(walls[True]), statistics.median(walls[False])
    return MainJobResult(config=str(config), steps=steps, wall_s_recorded=walls[True],
                         wall_s_unrecorded=walls[False], rc=rcs, log_messages=messages,
                         ticks_per_s=steps / rec, recorder_overhead=(rec - norec) / rec)


PROFILE_FROM_TICK = 300
"""Profiling starts at this tick (past start-up and the first topology switches)."""


def profile_section(ctx: Context, seconds: float, seed: int,
                    anatomy_duration: float = 3.0) -> ProfileResult:
    """py-spy --gil on world, agent 1 and launcher of an N = 3 run, then stop the run."""
    n, duration = 3, 300.0  # long enough never to end first: the run is stopped (SIGINT)
    bc = write_config(ctx.work / "prof_n3.toml", n, spacing=200, duration=duration, seed=seed)
    at = PROFILE_FROM_TICK / bc.steps
    hooks = Hooks(None, cpu_at=None, profile_at=at, stop_after_profile=True,
                  profiler=PySpyProfiler(seconds, ctx.results, "runtime"))
    rt = run_swarm_up(bc, ctx.work / "prof_up", (), hooks, seconds + 60, ctx.quiet)
    if rt.profile is not None:
        rt.profile.per_tick(rt.clock.ticks_per_s)
    hooks = Hooks(None, cpu_at=None, profile_at=at, stop_after_profile=True,
                  profiler=PySpyProfiler(seconds, ctx.results, "baseline"))
    bare = run_bare(bc, None, (), hooks, seconds + 60, ctx.quiet, BASELINE)
    if bare.profile is not None:
        bare.profile.per_tick(bare.clock.ticks_per_s)
    out = ProfileResult(
        method=f"py-spy record --nonblocking --gil -r 250, {seconds:g} s, world + agent 1 + "
               f"launcher at once, from tick ~{PROFILE_FROM_TICK}; "
               "busy = samples holding the GIL / (s x rate)",
        runtime=rt.profile, baseline=bare.profile,
        runtime_ticks_per_s_while_profiled=rt.clock.ticks_per_s,
        baseline_ticks_per_s_while_profiled=bare.clock.ticks_per_s)
    # Tick anatomy: an observer that hears every message of the tick, timed by router stamps.
    topics = (Topic.STATE, Topic.POSE, Topic.CMD)
    bc_a = write_config(ctx.work / "anat_n3.toml", n, spacing=200, duration=anatomy_duration,
                        seed=seed)
    rt = run_swarm_up(bc_a, ctx.work / "anat_up", topics, Hooks(None, cpu_at=None), 300,
                      ctx.quiet)
    out.anatomy["runtime"] = anatomy(rt.heard, bc_a.steps)
    replay = None
    if rt.trajectory is not None and rt.trajectory.exists():
        replay = trajectory_replay(rt.trajectory, bc_a.steps, ctx.work / "anat_poses.json")
    for name, flags in (("baseline", BASELINE),
                        ("baseline, direct callbacks", VARIANTS["direct callbacks"])):
        bare = run_bare(bc_a, replay, topics, Hooks(None, cpu_at=None), 300, ctx.quiet, flags)
        out.anatomy[name] = anatomy(bare.heard, bc_a.steps)
    return out
