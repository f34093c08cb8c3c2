"""``swarm replay --verify``: every command of a log recomputed from its inputs.

Lockstep: for robot i at tick k, its own RobotState of tick k, the Pose messages of tick k of
every other robot (the control law itself keeps only those within R_s), and, if it follows a
virtual leader, that leader's LeaderRef of tick k; then :func:`swarm.law.control.control_step`,
exactly as the agent calls it. JSON floats round-trip exactly, so the recomputed command must
equal the logged one in every field, bit for bit. Complete, not just consistent: every
RobotState the world sent must be answered by exactly one command (unless the world logged
that robot's missed deadline at that tick, or had given it up as unresponsive or lost); a
command that is missing, duplicated, malformed (does not decode), or answers no state is a
divergence, named by robot and tick.

Realtime: an agent computes from the latest data it has, so each command records its inputs
(its state's tick, each neighbour's pose tick, the reference's tick); the same
:func:`~swarm.law.control.control_step` on exactly those logged messages must give the logged
command. A command whose inputs the recorder did not get (a realtime publisher drops rather
than block) is counted as unverifiable, never as a match. Which commands should exist is not
checkable in realtime (an agent controls at its rate, on its clock); duplicates and
malformed commands still are.

Both modes: every virtual leader's LeaderRef of tick k must be the reference its path gives at
tick k (:func:`swarm.law.paths.references`, what the leader process and both sims compute from
the config), in every field; a steered leader's come from a person and are only used.

A log that is not finished says which ticks it covers, and is not called a match. A log that
does not reach the run's end (a recorder killed mid-run, the run stopped early, ``swarm log
recover``'s copy of such a log) is cut somewhere in its last ticks: a lockstep tick's
messages come state, poses, commands, so from the last tick that has a command on, whatever
is missing (a command, a pose or reference a command needs) is the cut, not a divergence; it
is counted in :attr:`VerifyResult.cut` and the verdict is INCOMPLETE.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field

from swarm.config.model import Config, Mode
from swarm.law.control import Reference, control_step
from swarm.law.controller import OVERRAN, Controller
from swarm.law.params import LawParams
from swarm.law.paths import courses, references
from swarm.wire.codec import decode
from swarm.wire.keys import Kind, parse
from swarm.wire.messages import (
    NO_PEER,
    Event,
    EventKind,
    LeaderRef,
    MessageError,
    Pose,
    RobotState,
    WheelCommand,
)

from .logfile import LogMessage, LogReadout
from .metadata import time_base_ns
from .readback import controller_of

__all__ = ["REFERENCE", "UNVERIFIABLE", "Divergence", "VerifyResult", "verify_log"]

_WORLD_GAVE_UP = frozenset({EventKind.UNRESPONSIVE, EventKind.ROBOT_LOST})
_WORLD_TOOK_BACK = frozenset({EventKind.RESPONSIVE, EventKind.ROBOT_REJOINED})


UNVERIFIABLE = "unverifiable"
"""A realtime command whose inputs are not all in the log: neither a match nor a divergence."""
REFERENCE = "reference differs from its path"
"""A LeaderRef that is not the reference its leader's path gives at its tick."""


@dataclass(frozen=True)
class Divergence:
    robot: int
    tick: int
    """-1 where unknown (a malformed realtime command: log times are wall times)."""
    kind: str
    """"differs", "missing", "duplicated", "malformed", "unasked", "no inputs",
    :data:`UNVERIFIABLE`, or :data:`REFERENCE` (``robot``: the leader's follower)."""
    detail: str = ""

    def describe(self) -> str:
        what = f"{self.kind}: {self.detail}" if self.detail else self.kind
        tick = "?" if self.tick < 0 else self.tick
        noun = "its leader's" if self.kind == REFERENCE else "command"
        return f"robot {self.robot}, tick {tick}: {noun} {what}"


@dataclass
class VerifyResult:
    checked: int = 0
    """Commands recomputed and compared."""
    references: int = 0
    """Leader references recomputed from their paths and compared."""
    divergences: list[Divergence] = field(default_factory=list)
    first_tick: int | None = None
    last_tick: int | None = None
    """The ticks the log's states cover."""

    unverifiable: list[Divergence] = field(default_factory=list)
    """Realtime commands whose inputs are not all in the log."""
    cut_from: int | None = None
    """A lockstep log that does not reach the run's end: the tick its cut tail starts at."""
    cut: int = 0
    """Commands of the cut tail that are missing, or whose inputs are (neither judged)."""
    controller: str | None = None
    """The user controller recomputed (its name), or None: the paper's law."""
    over_budget: int = 0
    """A user controller's calls over its budget (its agent said so, its command is a stop):
    wall time, not a function of the inputs, so neither judged."""

    @property
    def first(self) -> Divergence | None:
        return min(self.divergences, key=lambda d: (d.tick, d.robot), default=None)


@dataclass
class _Inputs:
    states: dict[int, RobotState] = field(default_factory=dict)
    poses: dict[int, Pose] = field(default_factory=dict)
    refs: dict[int, LeaderRef] = field(default_factory=dict)
    cmds: dict[int, list[WheelCommand]] = field(default_factory=lambda: defaultdict(list))
    excused: set[int] = field(default_factory=set)
    """Robots the world did not wait for at this tick (missed deadline, given up)."""


def _tick_of(m: LogMessage, base_ns: int, dt: float) -> int:
    """A lockstep message's tick from its log time (recording start + sim time)."""
    return round((m.log_time - base_ns) / 1e9 / dt)


def _expected(cmd_id: int, tick: _Inputs, cfg: Config, law: LawParams,
              controller: Controller | None) -> WheelCommand | str:
    own = tick.states[cmd_id]
    peer_ids = sorted(j for j in tick.poses if j != cmd_id)
    peers = [(tick.poses[j].x, tick.poses[j].y, tick.poses[j].theta) for j in peer_ids]
    ref = None
    lv = cfg.leader_of(cmd_id)
    if lv is not None:
        r = tick.refs.get(lv.id)
        if r is None:
            return f"no LeaderRef of leader {lv.id} at this tick in the log"
        ref = Reference.of(r)
    return control_step(cmd_id, own.tick, own.t, (own.x, own.y, own.theta), peer_ids, peers,
                        ref, law, controller=controller, peer_ticks=[own.tick] * len(peer_ids),
                        ref_tick=own.tick if ref is not None else NO_PEER)


def _from_recorded(cmd: WheelCommand, by_tick: dict[int, _Inputs], cfg: Config,
                   law: LawParams, controller: Controller | None) -> WheelCommand | str:
    """A realtime command recomputed from the inputs it records, or which is not logged."""
    own = by_tick[cmd.tick].states.get(cmd.id) if cmd.tick in by_tick else None
    if own is None:
        return f"its state (tick {cmd.tick}) is not in the log"
    if len(cmd.neighbour_ticks) != len(cmd.neighbours):
        return "it does not record its inputs' ticks (a log of an older swarm)"
    peers = []
    for j, tj in zip(cmd.neighbours, cmd.neighbour_ticks, strict=True):
        pose = by_tick[tj].poses.get(j) if tj in by_tick else None
        if pose is None:
            return f"the pose of robot {j} at tick {tj} is not in the log"
        peers.append((pose.x, pose.y, pose.theta))
    ref = None
    lv = cfg.leader_of(cmd.id)
    if lv is not None and cmd.ref_tick >= 0:
        r = by_tick[cmd.ref_tick].refs.get(lv.id) if cmd.ref_tick in by_tick else None
        if r is None:
            return f"the LeaderRef of leader {lv.id} at tick {cmd.ref_tick} is not in the log"
        ref = Reference.of(r)
    return control_step(cmd.id, own.tick, own.t, (own.x, own.y, own.theta), cmd.neighbours,
                        peers, ref, law, controller=controller, peer_ticks=cmd.neighbour_ticks,
                        ref_tick=cmd.ref_tick)


def _whole(tick: _Inputs, cfg: Config) -> bool:
    """Every input of the tick's commands is in the log: each robot's pose but those the
    world did not wait for, and each leader's reference."""
    return ({r.id for r in cfg.robots} - tick.excused <= tick.poses.keys()
            and {lv.id for lv in cfg.leaders} <= tick.refs.keys())


def _differences(want: WheelCommand, got: WheelCommand) -> str:
    fields = [f for f in WheelCommand.__struct_fields__ if getattr(want, f) != getattr(got, f)]
    return "; ".join(f"{f} recomputed {getattr(want, f)!r}, logged {getattr(got, f)!r}"
                     for f in fields)


def verify_log(log: LogReadout, cfg: Config) -> VerifyResult:
    """Check every command the log should hold (it must keep the tick topics and events),
    recomputed with the paper's law or the run's controller, found from the log
    (:func:`runlog.readback.controller_of`: LogError if it cannot be)."""
    controller = controller_of(log, cfg)
    base = time_base_ns(log.metadata)
    by_tick: dict[int, _Inputs] = defaultdict(_Inputs)
    res = VerifyResult(controller=None if controller is None else controller.name)
    events: list[Event] = []
    faults: dict[int, list[tuple[int, bool]]] = {}
    """Each agent's controller faults: (tick, whether it overran its budget)."""
    for m in log.messages:
        key = parse(m.topic)
        if key is None or key.model is None or key.kind is Kind.CLOCK:
            continue
        try:
            msg = decode(key.model, m.data, m.topic)
        except MessageError as err:
            if key.kind is Kind.CMD and key.id is not None:
                at = _tick_of(m, base, cfg.run.dt) if cfg.run.mode is Mode.LOCKSTEP else -1
                res.divergences.append(Divergence(key.id, at, "malformed", str(err)))
            continue
        if isinstance(msg, RobotState):
            by_tick[msg.tick].states[msg.id] = msg
        elif isinstance(msg, Pose):
            by_tick[msg.tick].poses[msg.id] = msg
        elif isinstance(msg, LeaderRef):
            by_tick[msg.tick].refs[msg.id] = msg
        elif isinstance(msg, WheelCommand):
            by_tick[msg.tick].cmds[msg.id].append(msg)
        elif isinstance(msg, Event) and msg.role == "world":
            events.append(msg)
        elif isinstance(msg, Event) and msg.kind is EventKind.CONTROLLER_FAULT:
            faults.setdefault(msg.id, []).append((msg.tick, OVERRAN in msg.detail))
    if cfg.run.mode is Mode.LOCKSTEP:
        _excuse(by_tick, events)
    # The states of tick cfg.steps are the run's last poses: nothing answers them.
    ticks = {k: t for k, t in by_tick.items() if k < cfg.steps}
    state_ticks = [k for k, t in ticks.items() if t.states]
    if state_ticks:
        res.first_tick, res.last_tick = min(state_ticks), max(state_ticks)
    _check_references(res, by_tick, cfg)
    law = LawParams.of(cfg)
    final = by_tick.get(cfg.steps)
    if cfg.run.mode is Mode.LOCKSTEP and (final is None or not final.states):
        res.cut_from = max((k for k, t in ticks.items() if t.cmds), default=0)
    for k in sorted(ticks):
        tick = ticks[k]
        for i in sorted(tick.states.keys() | tick.cmds.keys()):
            cmds = tick.cmds.get(i, [])
            if len(cmds) > 1:
                same = sum(c == cmds[0] for c in cmds)
                res.divergences.append(Divergence(
                    i, k, "duplicated", f"{len(cmds)} commands, {same} identical"))
            if cfg.run.mode is Mode.REALTIME:
                if cmds:
                    _compare(res, cmds[0], _from_recorded(cmds[0], by_tick, cfg, law, controller),
                             UNVERIFIABLE, faults)
                continue
            if i not in tick.states:
                res.divergences.append(Divergence(i, k, "unasked", "it answers no logged state"))
            elif res.cut_from is not None and k >= res.cut_from and (
                    not cmds or not _whole(tick, cfg)):
                res.cut += i not in tick.excused
            elif not cmds:
                if i not in tick.excused:
                    res.divergences.append(Divergence(i, k, "missing"))
            else:
                _compare(res, cmds[0], _expected(i, tick, cfg, law, controller),
                         "no inputs", faults)
    return res


def _overran(faults: list[tuple[int, bool]], cmd: WheelCommand) -> bool:
    """Whether ``cmd`` is the stop of a call over its controller's budget: a stop, and the
    latest fault its agent reported at or before its tick (one event per run of faults) was
    an overrun."""
    if (cmd.u, cmd.omega, cmd.w_left, cmd.w_right) != (0.0, 0.0, 0.0, 0.0) or cmd.extras:
        return False
    latest = [over for tick, over in faults if tick <= cmd.tick]
    return bool(latest) and latest[-1]


def _check_references(res: VerifyResult, by_tick: dict[int, _Inputs], cfg: Config) -> None:
    """Every logged LeaderRef of a leader on a path against its path's reference."""
    logged = sorted(k for k, t in by_tick.items() if t.refs)
    lvs = sorted(cfg.leaders, key=lambda lv: lv.id)
    for lv, course in zip(lvs, courses(cfg), strict=True):
        if course.steer is not None or not logged:
            continue
        path = references(course, cfg.run.dt)
        k = 0
        want = next(path)
        for tick in logged:
            got = by_tick[tick].refs.get(lv.id)
            if got is None:
                continue
            while k < tick:
                want, k = next(path), k + 1
            res.references += 1
            fields = [f"{name} logged {getattr(got, name)!r}, path {getattr(want, name)!r}"
                      for name in Reference._fields if getattr(got, name) != getattr(want, name)]
            if fields:
                res.divergences.append(Divergence(lv.follower, tick, REFERENCE,
                                                  f"leader {lv.id}: " + "; ".join(fields)))


def _compare(res: VerifyResult, logged: WheelCommand, want: WheelCommand | str,
             no_inputs: str, faults: dict[int, list[tuple[int, bool]]]) -> None:
    if isinstance(want, str):
        d = Divergence(logged.id, logged.tick, no_inputs, want)
        (res.unverifiable if no_inputs == UNVERIFIABLE else res.divergences).append(d)
        return
    if want != logged and _overran(faults.get(logged.id, []), logged):
        res.over_budget += 1
        return
    res.checked += 1
    if want != logged:
        res.divergences.append(Divergence(logged.id, logged.tick, "differs",
                                          _differences(want, logged)))


def _excuse(ticks: dict[int, _Inputs], events: list[Event]) -> None:
    """Mark the robots the world did not wait for: a missed deadline at a tick, and every tick
    from being given up (unresponsive, lost) to being taken back."""
    gone: dict[int, int] = {}
    for e in sorted(events, key=lambda e: e.tick):
        if e.kind is EventKind.MISSED_DEADLINE:
            ticks[e.tick].excused.add(e.peer)
        elif e.kind in _WORLD_GAVE_UP:
            gone.setdefault(e.peer, e.tick)
        elif e.kind in _WORLD_TOOK_BACK and e.peer in gone:
            for k in range(gone.pop(e.peer), e.tick + 1):
                ticks[k].excused.add(e.peer)
    last = max(ticks, default=0)
    for peer, since in gone.items():
        for k in range(since, last + 1):
            ticks[k].excused.add(peer)
