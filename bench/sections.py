"""The sections that start runs: each a config run by ``swarm up`` and by the bare baseline,
then by their variants (:class:`~bench.harness.Side`), through the one harness."""

from __future__ import annotations

import re
import statistics
import subprocess
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from .bare import LOWLATENCY
from .harness import SWARM, BenchConfig, Hooks, Quiet, RunResult, Side, run, write_config
from .measure import (
    Topic,
    anatomy,
    latency,
    memory_by_role,
    neighbourhood,
    received_bare,
    received_runtime,
    trajectory_replay,
)
from .pyspy import PySpyProfiler, per_tick
from .results import Latency, LockstepRow, MainJobResult, ProfileResult, RealtimeResult, RunSummary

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
RUNTIME_LOWLATENCY = "lowlatency transport ([zenoh] table)"
RUNTIME_OWN_ROUTER = "router of its own (swarm router, as across hosts)"
BARE_PRIORITY = "at the runtime's SCHED_FIFO priority (--priority)"
LOCKSTEP_RUNTIME: Mapping[str, Side] = {
    RUNTIME_LOWLATENCY: Side(config={"zenoh_table": LOWLATENCY}),
    RUNTIME_OWN_ROUTER: Side(own_router=True)}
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


@dataclass(frozen=True)
class Context:
    """Where the runs write (configs, run directories, py-spy files), and the quiet wait."""

    work: Path
    results: Path
    quiet: Quiet

    def run(self, bc: BenchConfig, side: Side, tag: str, topics: Sequence[Topic] = (),
            hooks: Hooks | None = None, timeout: float = 400,
            replay: Path | None = None) -> RunResult:
        return run(bc, side, self.work / tag, topics, hooks or Hooks(None), timeout,
                   self.quiet, replay)


def _summary(runs: Sequence[RunResult], bare: bool) -> RunSummary:
    """The median run's figures (by ticks/s), with every run's rate."""
    ok = sorted((r for r in runs if r.clock.ticks_per_s), key=lambda r: r.clock.ticks_per_s or 0)
    rep = ok[(len(ok) - 1) // 2] if ok else runs[0]
    c = rep.clock
    s = RunSummary(ticks_per_s=c.ticks_per_s, ticks_per_s_runs=[r.clock.ticks_per_s for r in runs],
                   tick_ms_p50=c.tick_ms_p50, tick_ms_p99=c.tick_ms_p99, ticks_seen=c.ticks_seen,
                   stamp=c.stamp, cpu=rep.cpu,
                   cores_busy_foreign_runs=[None if r.cpu is None else r.cpu.cores_busy_foreign
                                            for r in runs])
    if bare:
        s.timed_out = any(r.timed_out for r in runs)
        s.errors = [x for r in runs for x in r.results if "error" in x][:3]
        return s
    s.wall_ticks_per_s, s.startup_s, s.events = rep.wall_ticks_per_s, runs[0].startup_s, \
        runs[0].events
    s.rc = [r.rc for r in runs]
    if (failed := next((r for r in runs if r.rc != 0), None)) is not None:
        s.stdout_tail = failed.stdout[-8:]
    return s


def lockstep_pair(ctx: Context, n: int, spacing: float, duration: float, seed: int, tag: str,
                  *, mem: bool = True, repeats: int = 1, variants: Sequence[str] = ()
                  ) -> LockstepRow:
    """``swarm up`` and the baseline replaying its trajectory, interleaved ``repeats`` times
    (the median's figures); then, with ``variants``, the runtime's and those of the baseline."""
    tag = f"{tag}_n{n}"
    bc = write_config(ctx.work / f"{tag}.toml", n, spacing=spacing, duration=duration, seed=seed)
    ups: list[RunResult] = []
    bares: list[RunResult] = []
    replay: Path | None = None
    for rep in range(repeats):
        mem_at = 0.5 if mem and rep == 0 else None
        ups.append(ctx.run(bc, UP, f"{tag}_up{rep}", (Topic.STATUS,), Hooks(mem_at)))
        traj = ups[-1].trajectory
        if replay is None and traj is not None and traj.exists():
            replay = trajectory_replay(traj, bc.plan.steps, ctx.work / f"{tag}_poses.json")
        bares.append(ctx.run(bc, BASELINE, f"{tag}_bare{rep}", (), Hooks(mem_at), replay=replay))
    up, bare = ups[0], bares[0]
    row = LockstepRow(
        N=n, spacing_cm=spacing, steps=bc.plan.steps, duration_s=duration, repeats=repeats,
        R_s=bc.plan.R_s, cell_size=bc.plan.cell_size, runtime=_summary(ups, False),
        baseline=_summary(bares, True), tick_time_ratio_runtime_over_baseline=None,
        memory_runtime=memory_by_role(up.memory), memory_baseline=memory_by_role(bare.memory),
        received_runtime=received_runtime(up.heard[Topic.STATUS]),
        received_baseline=received_bare(bare.results), neighbourhood=None)
    a, b = row.runtime.ticks_per_s, row.baseline.ticks_per_s
    row.tick_time_ratio_runtime_over_baseline = (b / a) if a and b else None
    try:
        assert up.trajectory is not None
        row.neighbourhood = neighbourhood(up.trajectory, bc.plan.steps, bc.plan.R_s,
                                          bc.plan.cell_size)
    except (OSError, KeyError, ValueError) as err:
        row.neighbourhood_error = str(err)
    if variants:
        for i, (name, side) in enumerate(LOCKSTEP_RUNTIME.items()):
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
    topics = (Topic.STATE, Topic.CMD)

    def lat(side: Side, tag: str, hooks: Hooks | None = None) -> tuple[Latency, RunResult]:
        r = ctx.run(bc, side, f"rt_n{n}_{tag}", topics, hooks, timeout)
        return latency(r.heard[Topic.STATE], r.heard[Topic.CMD], 10,
                       int(0.95 * bc.plan.steps), period_ms), r

    # memory at 97 % (reading smaps takes the observer's GIL), after the ticks that count
    (up_lat, up), (bare_lat, bare) = lat(UP, "up", Hooks(0.97)), lat(BASELINE, "bare", Hooks(0.97))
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
        baseline_world_ticks_per_s=bare.clock.ticks_per_s, runtime_events=up.events,
        runtime_rc=up.rc, memory_runtime=memory_by_role(up.memory),
        memory_baseline=memory_by_role(bare.memory),
        runtime_variants={name: v[0] for name, v in runtime.items()},
        variants={name: lat(side, f"bare_v{i}")[0]
                  for i, (name, side) in enumerate(bare_sides.items())},
        steal=(up.steal, bare.steal),
        self_report=next((x for x in recorded.stdout if x.startswith("realtime timing:")),
                         "(swarm up printed no timing)"))


_WROTE = re.compile(r"recorder: wrote (\d+) messages")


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
                found = _WROTE.findall((out / "roles" / "recorder.log").read_text(
                    errors="replace"))
                messages = int(found[-1]) if found else None
    rec, norec = statistics.median(walls[True]), statistics.median(walls[False])
    return MainJobResult(config=str(config), steps=steps, wall_s_recorded=walls[True],
                         wall_s_unrecorded=walls[False], rc=rcs, log_messages=messages,
                         ticks_per_s=steps / rec, recorder_overhead=(rec - norec) / rec)


PROFILE_FROM_TICK = 300
"""Profiling starts at this tick (past start-up and the first topology switches)."""


def profile_section(ctx: Context, seconds: float, seed: int,
                    anatomy_duration: float = 3.0) -> ProfileResult:
    """py-spy --gil on the world, agent 1 and the launcher of an N = 3 run, then the run is
    stopped; and the tick anatomy of N = 3 runs, heard whole."""
    # 300 s: long enough never to end first (the run is stopped)
    bc = write_config(ctx.work / "prof_n3.toml", 3, spacing=200, duration=300.0, seed=seed)
    prof = {}
    for name, side in (("runtime", UP), ("baseline", BASELINE)):
        hooks = Hooks(None, cpu_at=None, profile_at=PROFILE_FROM_TICK / bc.plan.steps,
                      stop_after_profile=True,
                      profiler=PySpyProfiler(seconds, ctx.results, name))
        r = ctx.run(bc, side, f"prof_{name}", (), hooks, seconds + 60)
        if r.profile is not None:
            per_tick(r.profile, r.clock.ticks_per_s)
        prof[name] = r
    out = ProfileResult(
        method=f"py-spy record --nonblocking --gil -r 250, {seconds:g} s, world + agent 1 + "
               f"launcher at once, from tick ~{PROFILE_FROM_TICK}; "
               "busy = samples holding the GIL / (s x rate)",
        runtime=prof["runtime"].profile, baseline=prof["baseline"].profile,
        runtime_ticks_per_s_while_profiled=prof["runtime"].clock.ticks_per_s,
        baseline_ticks_per_s_while_profiled=prof["baseline"].clock.ticks_per_s)
    # the tick anatomy: an observer that hears every message of the tick
    topics = (Topic.STATE, Topic.POSE, Topic.CMD)
    bc = write_config(ctx.work / "anat_n3.toml", 3, spacing=200, duration=anatomy_duration,
                      seed=seed)
    up = ctx.run(bc, UP, "anat_up", topics, Hooks(None, cpu_at=None), 300)
    out.anatomy["runtime"] = anatomy(up.heard, bc.plan.steps)
    replay = None
    if up.trajectory is not None and up.trajectory.exists():
        replay = trajectory_replay(up.trajectory, bc.plan.steps, ctx.work / "anat_poses.json")
    for name, side in (("baseline", BASELINE),
                       ("baseline, direct callbacks", VARIANTS["direct callbacks"])):
        r = ctx.run(bc, side, f"anat_{name}", topics, Hooks(None, cpu_at=None), 300, replay)
        out.anatomy[name] = anatomy(r.heard, bc.plan.steps)
    return out
