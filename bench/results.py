"""Every figure of the benchmark's JSON, as data.

:func:`bench.report.write_json` writes a :class:`Report` whole (``dataclasses.asdict``), so
the JSON's key paths are these classes' fields; ``tests/bench/report_keys.txt`` holds them
and ``tests/bench/test_keys.py`` fails on any that appears, goes or is renamed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass
class CpuUsage:
    """CPU per tick between two snapshots, by role (summed, per process) and thread group."""

    ticks: int
    wall_s: float
    per_role_ms_per_tick: dict[str, float]
    per_process_ms_per_tick: dict[str, float]
    threads_ms_per_tick_per_process: dict[str, dict[str, float]]
    ours_ms_per_tick: float  # every process of the run, and the bench's own
    ours_sys_fraction: float | None
    cores_busy_ours: float | None
    cores_busy_foreign: float | None  # other processes in the same window
    cores: int


@dataclass(frozen=True)
class RoleMemory:
    """Resident memory of one role's processes: how many, the mean and the largest, MB."""
    n: int
    rss_mb_mean: float
    rss_mb_max: float
    uss_mb_mean: float
    uss_mb_max: float
    pss_mb_mean: float
    threads: int


@dataclass(frozen=True)
class LatencyStats:
    """state(i, k) -> cmd(i, k) in ms, over every pair, and over the first cmd of each tick."""

    pairs: int
    p50_ms: float | None
    p90_ms: float | None
    p99_ms: float | None
    max_ms: float | None
    first_of_tick_p50_ms: float | None
    first_of_tick_p99_ms: float | None
    over_period: int | None = None  # commands later than one control period (wall ms)


@dataclass(frozen=True)
class Latency:
    """State → command latency: on the router's stamps, and at the observer's callbacks."""
    router: LatencyStats  # timed by the router's stamps (the primary figure)
    arrival: LatencyStats  # the same pairs timed at the observer's callbacks


@dataclass(frozen=True)
class Neighbourhood:
    """Peers within R_s, and in the agent's 3×3 block of cells: means over agents and ticks."""

    neighbours_mean: float
    neighbours_max: int
    block_peers_mean: float
    block_peers_max: int


@dataclass(frozen=True)
class Received:
    """Pose messages an agent received per tick (summed over its peers), over the agents."""

    agents_reporting: int
    received_per_tick_mean: float | None
    received_per_tick_max: float | None = None
    status_neighbours_mean: float | None = None
    missed: int = 0  # missed deadlines (the runtime's: as its agents report them)


@dataclass(frozen=True)
class Phase:
    """One phase of a tick's work: p50 and mean, µs."""
    p50_us: float | None
    mean_us: float


@dataclass
class PySpySummary:
    """A py-spy profile of one process, summarised."""
    samples: int
    busy_fraction_of_one_core: float | None  # samples holding the GIL / (s x rate)
    threads: dict[str, int]
    self_: list[tuple[str, int, float]]  # (function (file:line), samples, % of samples)
    inclusive: list[tuple[str, int, float]]  # (function (file), samples, %) on the stack
    file: str = ""
    gil_us_per_tick: float | None = None


@dataclass
class Profiled:
    """The recordings of one run, by what was profiled ("world", "agent", "launcher")."""

    mode: str = ""
    rate: int = 0
    seconds: float = 0.0
    roles: dict[str, PySpySummary] = field(default_factory=dict)
    errors: dict[str, str] = field(default_factory=dict)


@dataclass
class SimRow:
    """``swarm sim`` at one N on one path ("vectorized" or "exact")."""

    n: int
    path: str
    config: str
    ticks: int
    robot_steps: int
    command_s: float | None = None  # the whole command, start-up included
    command_sim_s: float | None = None  # the sim's share as the command prints it
    inproc_sim_s: float | None = None  # simulate() alone, warm: the best of the repeats
    phases_s: dict[str, float] = field(default_factory=dict)  # in-process: load, save, summary
    backend: str = ""

    @property
    def command_rate(self) -> float | None:
        """Robot-steps per second of the whole ``swarm sim`` command (None when not run)."""
        return self.robot_steps / self.command_s if self.command_s else None

    @property
    def inproc_rate(self) -> float | None:
        """Robot-steps per second of the simulation alone, in process (None when not run)."""
        return self.robot_steps / self.inproc_sim_s if self.inproc_sim_s else None


@dataclass
class RunSummary:
    """One run's steady tick rate (``world/clock``, router stamps where every clock has one),
    or one side of a pair (runtime or baseline): its median run's figures, every run's rate."""

    ticks_per_s: float | None = None
    ticks_per_s_runs: list[float | None] = field(default_factory=list)
    tick_ms_p50: float | None = None
    tick_ms_p99: float | None = None
    ticks_seen: int = 0
    stamp: str = "observer arrival"
    cpu: CpuUsage | None = None  # of the median run, in its mid-run window
    cores_busy_foreign_runs: list[float | None] = field(default_factory=list)
    wall_ticks_per_s: float | None = None  # ticks / ("all N roles live" -> final clock)
    startup_s: float | None = None  # from starting swarm up to its "all N roles live"
    rc: list[int | None] = field(default_factory=list)
    events: str = ""
    stdout_tail: list[str] = field(default_factory=list)  # swarm up's last lines, if it failed
    timed_out: bool = False
    errors: list[dict[str, Any]] = field(default_factory=list)  # baseline processes that failed


@dataclass
class MainJobResult:
    """``swarm up CONFIG`` as a user runs it, with its recorder and with ``--no-record``."""

    config: str
    steps: int
    wall_s_recorded: list[float]
    wall_s_unrecorded: list[float]
    rc: list[int]
    log_messages: int | None  # in the last recorded run's log, as its recorder reported
    ticks_per_s: float | None = None  # steps / median recorded wall (start-up included)
    recorder_overhead: float | None = None  # (recorded - unrecorded) / recorded, medians


@dataclass
class LockstepRow:
    """Lockstep at one N: ``swarm up`` beside the baseline replaying the same trajectory."""

    N: int
    spacing_cm: float
    steps: int
    duration_s: float
    repeats: int
    R_s: float
    cell_size: float  # the pose cell edge s = R_s + 4 v_max dt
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
    variants: dict[str, RunSummary] = field(default_factory=dict)


@dataclass
class RealtimeResult:
    """One realtime run: its size and rates, and the control timing measured."""
    N: int
    control_rate_hz: float
    dt: float
    duration_s: float
    period_ms: float  # one control period, wall ms: a command later than it came too late
    priority: int  # the runtime's [realtime] priority (its tick path's SCHED_FIFO; 0: off)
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
    steal: tuple[float | None, float | None] = (None, None)  # the host's, runtime / baseline
    self_report: str = ""  # the recorded run's own "realtime timing: ..." line


@dataclass
class ProfiledAt:
    """py-spy profiles of the runtime's and the baseline's busiest processes at one more N."""
    n: int
    runtime: Profiled | None
    baseline: Profiled | None
    runtime_ticks_per_s_while_profiled: float | None
    baseline_ticks_per_s_while_profiled: float | None


@dataclass
class ProfileResult:
    """py-spy profiles of the runtime's and the baseline's busiest processes (N = 3; the
    larger sizes in ``more_sizes``)."""
    method: str
    runtime: Profiled | None
    baseline: Profiled | None
    runtime_ticks_per_s_while_profiled: float | None
    baseline_ticks_per_s_while_profiled: float | None
    anatomy: dict[str, dict[str, Phase]] = field(default_factory=dict)
    more_sizes: list[ProfiledAt] = field(default_factory=list)


@dataclass(frozen=True)
class ImportMemory:
    """What importing one module costs a fresh interpreter: RSS and USS, MB, or why not measured."""
    rss_mb: float | None = None
    uss_mb: float | None = None
    error: str | None = None


@dataclass(frozen=True)
class TargetResult:
    """A target of the brief beside the measured figure (:mod:`bench.targets`)."""

    name: str
    quantity: str
    requirement: str  # e.g. ">= 1000", "<= 1.5x baseline"
    value: float | None
    baseline: float | None
    met: bool
    detail: str = ""


@dataclass
class Report:
    """Every figure of one ``python -m bench`` run, as written to its JSON."""
    code: dict[str, Any]
    machine: dict[str, Any]
    commands: dict[str, str]
    micro: dict[str, float] | None = None
    import_memory: dict[str, ImportMemory] | None = None
    lockstep: list[LockstepRow] = field(default_factory=list)
    realtime: list[RealtimeResult] = field(default_factory=list)
    main: MainJobResult | None = None
    density: list[LockstepRow] = field(default_factory=list)
    memory: dict[str, dict[str, RoleMemory]] = field(default_factory=dict)  # by run, by role
    profile: ProfileResult | None = None
    sim: list[SimRow] = field(default_factory=list)
    elapsed_s: float = 0.0
    foreign_cores_before_each_run: list[float] = field(default_factory=list)
    targets: list[TargetResult] = field(default_factory=list)
    errors: dict[str, str] = field(default_factory=dict)  # failed sections: their traceback
