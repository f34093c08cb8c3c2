"""``swarm replay --verify``: every logged WheelCommand recomputed from the logged inputs.

For the command of robot i at tick k: its own RobotState of tick k, the Pose messages of tick
k of every other robot (the control law itself keeps only those within R_s), and, if it
follows a virtual leader, that leader's LeaderRef of tick k; then
:func:`swarm.control.control_step`, exactly as the agent calls it. JSON floats round-trip
exactly, so the recomputed wheel speeds must equal the logged ones bit for bit.

This checks lockstep logs: in realtime an agent computes from the latest data it has, not
from one tick's.
"""

from __future__ import annotations

from dataclasses import dataclass

from swarm.config import Config
from swarm.control import Reference, control_step

from .analysis import TickInputs, by_tick, logged_messages
from .logfile import LogReadout

__all__ = ["Divergence", "VerifyResult", "verify_log"]


@dataclass(frozen=True)
class Divergence:
    robot: int
    tick: int
    expected: tuple[float, float] | None
    logged: tuple[float, float]
    detail: str = ""

    def describe(self) -> str:
        exp = ("n/a" if self.expected is None
               else f"(w_left={self.expected[0]!r}, w_right={self.expected[1]!r})")
        line = (f"robot {self.robot}, tick {self.tick}: expected {exp}, logged "
                f"(w_left={self.logged[0]!r}, w_right={self.logged[1]!r})")
        return f"{line}; {self.detail}" if self.detail else line


@dataclass(frozen=True)
class VerifyResult:
    checked: int
    first: Divergence | None
    divergences: int


def _recompute(cmd_id: int, tick: TickInputs, cfg: Config
               ) -> tuple[tuple[float, float] | None, list[int], str]:
    """(w_left, w_right), N_i, or why the inputs of this tick are missing from the log."""
    own = tick.states.get(cmd_id)
    if own is None:
        return None, [], f"no RobotState of robot {cmd_id} at this tick in the log"
    peer_ids = sorted(j for j in tick.poses if j != cmd_id)
    peers = [(tick.poses[j].x, tick.poses[j].y) for j in peer_ids]
    ref = None
    lv = cfg.leader_of(cmd_id)
    if lv is not None:
        r = tick.refs.get(lv.id)
        if r is None:
            return None, [], f"no LeaderRef of leader {lv.id} at this tick in the log"
        ref = Reference.of(r)
    cmd = control_step(cmd_id, own.tick, own.t, (own.x, own.y, own.theta), peer_ids, peers, ref,
                       cfg)
    return (cmd.w_left, cmd.w_right), cmd.neighbours, ""


def verify_log(log: LogReadout, cfg: Config) -> VerifyResult:
    ticks, cmds = by_tick(logged_messages(log))
    first: Divergence | None = None
    count = 0
    for cmd in cmds:
        expected, neighbours, why = _recompute(cmd.id, ticks[cmd.tick], cfg)
        logged = (cmd.w_left, cmd.w_right)
        if expected == logged:
            continue
        count += 1
        if first is None:
            detail = why or (f"neighbours recomputed {neighbours}, logged {cmd.neighbours}"
                             if neighbours != sorted(cmd.neighbours) else "")
            first = Divergence(cmd.id, cmd.tick, expected, logged, detail)
    return VerifyResult(len(cmds), first, count)
