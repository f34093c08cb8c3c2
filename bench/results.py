"""The benchmark's results as data: one row per lockstep size, the realtime pair, the profile,
and the :class:`Report` that holds them (written as JSON by :mod:`bench.report`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .analysis import Neighbourhood, Phase, Received
from .measure import CpuUsage, Latency, RoleMemory
from .pyspy import Profiled
from .sim_speed import Row as SimRow

__all__ = [
    "ImportMemory",
    "LockstepRow",
    "MainJobResult",
    "ProfileResult",
    "RealtimeResult",
    "Report",
    "RunSummary",
    "SimRow",
    "TargetResult",
]


@dataclass
class RunSummary:
    """One side of a pair (runtime or baseline): the median of its repeated runs."""

    ticks_per_s: float | None
    ticks_per_s_runs: list[float | None]
    tick_ms_p50: float | None
    tick_ms_p99: float | None
    ticks_seen: int
    stamp: str
    cpu: CpuUsage | None
    """CPU per tick of the median run, in its mid-run window."""
    cores_busy_foreign_runs: list[float | None]
    wall_ticks_per_s: float | None = None
    startup_s: float | None = None
    rc: list[int | None] = field(default_factory=list)
    events: str = ""
    stdout_tail: list[str] = field(default_factory=list)
    """The last lines of ``swarm up`` when a run failed."""
    timed_out: bool = False
    errors: list[dict[str, Any]] = field(default_factory=list)
    """Baseline processes that failed (their output)."""


@dataclass
class MainJobResult:
    """The main job as a user runs it: ``swarm up CONFIG``, start-up, run and summary, with
    its recorder and with ``--no-record``, interleaved; wall time from spawn to exit."""

    config: str
    steps: int
    wall_s_recorded: list[float]
    wall_s_unrecorded: list[float]
    rc: list[int]
    log_messages: int | None
    """Messages in the last recorded run's log (as its recorder reported them)."""
    ticks_per_s: float | None = None
    """steps / median wall time of the recorded runs: start-up and summary included."""
    recorder_overhead: float | None = None
    """(median recorded - median unrecorded wall) / median recorded wall."""


@dataclass
class LockstepRow:
    """Lockstep at one N: ``swarm up`` beside the baseline replaying the same trajectory."""

    N: int
    spacing_cm: float
    steps: int
    duration_s: float
    repeats: int
    R_s: float
    cell_size: float
    """The config's R_s and the pose cell edge s = R_s + 4 v_max dt."""
    runtime: RunSummary
    baseline: RunSummary
    tick_time_ratio_runtime_over_baseline: float | None
    memory_runtime: dict[str, RoleMemory]
    memory_baseline: dict[str, RoleMemory]
    received_runtime: Received
    received_baseline: Received
    neighbourhood: Neighbourhood | None
    neighbourhood_error: str | None = None
    runtime_variants: dict[str, RunSummary] = field(default_factory=dict)
    """The runtime itself with a config change (the lowlatency transport's [zenoh] table)."""
    variants: dict[str, RunSummary] = field(default_factory=dict)
    """The baseline with one suggested change each (:data:`bench.sections.VARIANTS`)."""


@dataclass
class RealtimeResult:
    N: int
    control_rate_hz: float
    dt: float
    duration_s: float
    period_ms: float
    """One control period, wall ms: a command later than it came too late."""
    priority: int
    """The runtime's ``[realtime] priority`` (its tick path's SCHED_FIFO; 0: normal)."""
    method: str
    runtime: Latency
    baseline: Latency
    runtime_world_ticks_per_s: float | None
    baseline_world_ticks_per_s: float | None
    runtime_events: str
    runtime_rc: int | None
    memory_runtime: dict[str, RoleMemory]
    memory_baseline: dict[str, RoleMemory]
    runtime_variants: dict[str, Latency] = field(default_factory=dict)
    variants: dict[str, Latency] = field(default_factory=dict)
    steal: tuple[float | None, float | None] = (None, None)
    """The host's steal over the runtime's and the baseline's run (a share of CPU time)."""
    self_report: str = ""
    """The recorded run's own timing line (``swarm up``'s "realtime timing: ..."), beside
    what the observer measured of the same run."""


@dataclass
class ProfileResult:
    method: str
    runtime: Profiled | None
    baseline: Profiled | None
    runtime_ticks_per_s_while_profiled: float | None
    baseline_ticks_per_s_while_profiled: float | None
    anatomy: dict[str, dict[str, Phase]] = field(default_factory=dict)
    """"runtime", "baseline", "baseline, direct callbacks": tick phases (router stamps)."""


@dataclass(frozen=True)
class ImportMemory:
    rss_mb: float | None = None
    uss_mb: float | None = None
    error: str | None = None


@dataclass(frozen=True)
class TargetResult:
    """A target of the brief beside the measured figure (see :mod:`bench.targets`)."""

    name: str
    quantity: str
    requirement: str
    """E.g. ">= 1000", "<= 1.5x baseline"."""
    value: float | None
    baseline: float | None
    met: bool
    detail: str = ""


@dataclass
class Report:
    code: dict[str, Any]
    machine: dict[str, Any]
    commands: dict[str, str]
    micro: dict[str, float] | None = None
    import_memory: dict[str, ImportMemory] | None = None
    lockstep: list[LockstepRow] = field(default_factory=list)
    realtime: list[RealtimeResult] = field(default_factory=list)
    """One per robot count (N = 12, and the paper's N = 3)."""
    main: MainJobResult | None = None
    density: list[LockstepRow] = field(default_factory=list)
    memory: dict[str, dict[str, RoleMemory]] = field(default_factory=dict)
    """Per run ("lockstep N=12", "lockstep N=12 baseline", ...): memory by role, mid-run."""
    profile: ProfileResult | None = None
    sim: list[SimRow] = field(default_factory=list)
    """``swarm sim``, vectorized and exact, in-process and as the whole command."""
    elapsed_s: float = 0.0
    foreign_cores_before_each_run: list[float] = field(default_factory=list)
    targets: list[TargetResult] = field(default_factory=list)
    errors: dict[str, str] = field(default_factory=dict)
    """Sections that failed: the end of their traceback (the other sections still ran)."""
