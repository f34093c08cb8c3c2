"""What ``swarm up`` prints once its roles have stopped, and its exit code.

The run's trajectory comes from its one keeper (:attr:`launcher.plan.RunPlan.keeper`): the
file it saved, or, when the recorder did not finish, the log it left read back and saved
here; then the summary, the events by kind, which ROS 2 robots were driven, a realtime run's
control timing, where the files are, and one ``error:`` line per failure.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from runlog.logfile import LogError, read_metadata
from runlog.metadata import TIMING
from swarm.analysis.metrics import format_summary, summarize
from swarm.analysis.timing import format_timing, late_warning
from swarm.config.model import Mode
from swarm.sim.trajectory import Trajectory
from swarm.wire.messages import EventKind

from .children import Children
from .observer import Observer
from .plan import RunPlan

__all__ = ["report"]


@dataclass(frozen=True)
class _Kept:
    trajectory: Trajectory
    source: str
    """Where it came from, for the warning about missing samples."""
    saved: bool
    """Its keeper saved it (else it is read back from the log, to be saved here)."""


def _kept(plan: RunPlan, children: Children) -> _Kept | None:
    """The run as its keeper kept it, None when this host has nothing to summarise (the
    keeper runs elsewhere, or a clock that kept the run failed). A recorder that did not
    finish leaves its log: it is read back (as ``swarm log info`` does), LogError if it
    cannot be."""
    keeper = children.of(plan.keeper)
    if keeper is None:
        return None
    if keeper.proc.returncode == 0 and plan.traj_path.is_file():
        source = "the log" if keeper.spec.recorder else f"what the {keeper.name} kept"
        return _Kept(Trajectory.load(plan.traj_path), source, saved=True)
    if not keeper.spec.recorder:
        return None
    from runlog.logfile import read_log
    from runlog.readback import trajectory_of
    from runlog.topics import trajectory_topic

    log = read_log(plan.log_path, keep=trajectory_topic)
    return _Kept(trajectory_of(log, plan.cfg), "the log", saved=False)


def _summary(plan: RunPlan, children: Children, obs: Observer, last: int) -> None:
    """The trajectory's summary (and the trajectory saved, where its keeper could not)."""
    try:
        kept = _kept(plan, children)
    except LogError as err:
        if obs.tick >= 0:  # a run stopped before its first tick has nothing to read back
            children.failures.append(f"cannot read the run back: {err}")
        return
    if kept is None:
        return
    traj = kept.trajectory
    if not kept.saved:
        try:
            traj.save(plan.traj_path)
        except OSError as err:
            children.failures.append(f"{plan.traj_path}: cannot write ({err.strerror})")
    if len(traj.t) > 1:
        print(format_summary(summarize(traj)))
    if missing := (last + 1 - len(traj.t)) * len(plan.cfg.robots):
        print(f"warning: {missing} robot-state samples are missing from {kept.source}")


def _driven(detail: str) -> str:
    """A ``driven`` event's detail, short: ``driven 5.20 s of 12 s; gone since …`` ->
    ``5.20 s (gone since …)``."""
    head, _, rest = detail.partition("; ")
    short = head.removeprefix("driven ").split(" of ")[0]
    return short + (f" ({rest})" if rest else "")


def _timing(plan: RunPlan) -> None:
    """A realtime run's control timing, from the recorder's ``swarm.timing``, and a warning
    when more commands than ``[realtime] late_warning`` came later than one period."""
    timing = read_metadata(plan.log_path, TIMING)
    if not timing:
        return
    for line in format_timing(timing):
        print(line)
    if (warning := late_warning(timing, plan.cfg.realtime.late_warning)) is not None:
        print(warning, file=sys.stderr)


def report(plan: RunPlan, children: Children, obs: Observer, interrupted: bool) -> int:
    """Print the run's report; its exit code (130 interrupted, 1 on any failure or a run
    that ended early, else 0)."""
    cfg = plan.cfg
    last = max(0, min(obs.tick, cfg.steps))
    _summary(plan, children, obs, last)
    counts: dict[EventKind, int] = {}
    for e in obs.events:
        counts[e.kind] = counts.get(e.kind, 0) + 1
    if counts:
        print("events: " + ", ".join(f"{k.value} {n}" for k, n in sorted(counts.items())))
    if driven := sorted((e.peer, e.detail) for e in obs.events if e.kind is EventKind.DRIVEN):
        # a ROS 2 run: which robots the world drove, for how long, and which it never did
        print("driven: " + ", ".join(f"robot {i} {_driven(d)}" for i, d in driven))
    if cfg.run.mode is Mode.LOCKSTEP and last < cfg.steps:
        print(f"run ended at tick {last} of {cfg.steps}")
    if plan.records and cfg.run.mode is Mode.REALTIME:
        _timing(plan)
    if plan.records:
        print(f"log: {plan.log_path}")
    if plan.traj_path.exists():
        print(f"trajectories: {plan.traj_path}")
    if interrupted:
        return 130
    for f in children.failures:
        print(f"error: {f}", file=sys.stderr)
    return 1 if children.failures or last < cfg.steps else 0
