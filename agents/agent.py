"""The agent process of robot i: pose out under its cell, peers in from its 3×3 block only.

The :class:`~bus.role.Role`'s callbacks hand over validated messages, which :class:`_Inbox`
only stores; the control loop waits on it, computes with :func:`swarm.law.control.control_step`
and publishes. A pose callback wakes the loop only when the last awaited peer has arrived, so
a tick costs one thread hand-over, not one per message.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from collections.abc import Callable, Sequence
from contextlib import ExitStack

from bus.args import role_main
from bus.barrier import TickBarrier
from bus.link import Subscription
from bus.role import Publisher, Role
from swarm.config.model import Config, Mode
from swarm.law.control import Reference, control_step
from swarm.law.controller import Controller, ControllerError, load_controller
from swarm.law.params import LawParams
from swarm.wire.cells import CellTracker, cell_size, must_wait
from swarm.wire.messages import (
    NO_PEER,
    AgentStatus,
    EventKind,
    LeaderRef,
    PeerCount,
    Pose,
    RobotState,
    StatusCell,
    WheelCommand,
)

__all__ = ["main", "run_agent"]

_STATUS_EVERY = 1.0  # sim seconds between AgentStatus messages


class _Inbox(TickBarrier):
    """What the callbacks store, under one lock; the loop waits on its condition."""

    def __init__(self, me: int, leader: int | None) -> None:
        super().__init__()
        self.me, self.leader = me, leader
        self.state: RobotState | None = None
        self.peers: dict[int, Pose] = {}
        self.ref: LeaderRef | None = None
        self.received: Counter[int] = Counter()
        self.lost: set[int] = set()
        self.leader_gone = False
        """The leader's token went: no reference will come, the last one is held."""
        self.wake_from = 0
        """The first tick whose state wakes the loop (realtime skips the ticks between)."""

    def complete(self) -> bool:
        """Every awaited peer's pose came, and the leader's reference of the tick (or the
        leader is gone: its last reference is held)."""
        ref_ok = (self.leader is None or self.leader_gone
                  or (self.ref is not None and self.ref.tick >= self.await_tick))
        return not self.awaiting and ref_ok

    def on_state(self, msg: RobotState) -> None:
        with self.cond:
            self.state = msg
            if msg.tick >= self.wake_from:
                self.cond.notify()

    def on_pose(self, msg: Pose) -> None:
        if msg.id == self.me:
            return
        with self.cond:
            self.peers[msg.id] = msg
            self.received[msg.id] += 1
            self.arrived(msg.id, msg.tick)

    def on_ref(self, msg: LeaderRef) -> None:
        with self.cond:
            self.ref = msg
            if self.complete():
                self.cond.notify()

    def on_alive(self, peer: int, alive: bool) -> None:
        with self.cond:
            if not alive:
                self.lost.add(peer)
                self.gone(peer)
            else:
                self.lost.discard(peer)

    def on_leader(self, _: int, alive: bool) -> None:
        """The leader role's token (a vital role: the launcher stops the run without it)."""
        with self.cond:
            self.leader_gone = not alive
            if self.complete():
                self.cond.notify()


class _Agent:
    def __init__(self, role: Role, controller: Controller | None) -> None:
        self.role, self.controller = role, controller
        self.fault = ""
        """The last command's controller fault ("" if none): one event per run of them."""
        cfg, keys, me = role.cfg, role.keys, role.id
        self.cfg, self.keys, self.me = cfg, keys, me
        self.law = LawParams.of(cfg)
        lv = cfg.leader_of(me)
        self.inbox = _Inbox(me, None if lv is None else lv.id)
        self.v_max = cfg.robot.max_speed
        start = next(r.start for r in cfg.robots if r.id == me)
        self.cells = CellTracker(cell_size(cfg.potential.R_s, self.v_max, cfg.run.dt), *start[:2])
        self.starts = {r.id: (r.start[0], r.start[1]) for r in cfg.robots if r.id != me}
        self.subs: dict[tuple[int, int], Subscription] = {}
        self._resubscribe(self.cells.wanted())
        self._keep = [
            role.subscribe(keys.state(me), RobotState, self.inbox.on_state),
            role.watch("agent", self.inbox.on_alive),
        ]
        if lv is not None:
            self._keep += [role.subscribe(keys.ref(lv.id), LeaderRef, self.inbox.on_ref),
                           role.watch("leader", self.inbox.on_leader)]
        self.cmd_pub: Publisher[WheelCommand] = role.publisher(keys.cmd(me))
        self.status_pub: Publisher[AgentStatus] = role.publisher(keys.status(me),
                                                                 tick_path=False)
        self.zid = role.link.zid
        # The start cell's publisher is declared before the token: a Zenoh client sends only
        # to subscribers it knows of, and what it learns before its token is announced it
        # knows before the world's first state (one router, in order). Declared lazily at
        # the first pose, it could still be asking when pose(0) goes out, and drop it.
        self.pose_pubs: dict[tuple[int, int], Publisher[Pose]] = {
            self.cells.cell: role.publisher(keys.pose(self.cells.cell, me))}
        self.neighbours: list[int] = []
        self.safety_stopped = False
        self.missed = 0
        self.next_status = 0.0
        self.status_tick = -1
        """The tick of the last status published (the last tick's goes out with it)."""

    def _resubscribe(self, wanted: frozenset[tuple[int, int]]) -> None:
        """Declare the new cells first, then drop the old: coverage never has a hole."""
        if wanted == self.subs.keys():
            return
        for cell in sorted(wanted - self.subs.keys()):
            self.subs[cell] = self.role.subscribe(self.keys.pose_cell(cell), Pose,
                                                  self.inbox.on_pose)
        for cell in sorted(self.subs.keys() - wanted):
            self.subs.pop(cell).undeclare()

    def _publish_pose(self, st: RobotState) -> None:
        cell = self.cells.cell
        pub = self.pose_pubs.get(cell)
        if pub is None:
            for old in self.pose_pubs.values():
                old.undeclare()
            pub = self.role.publisher(self.keys.pose(cell, self.me))
            self.pose_pubs = {cell: pub}
        pub.put(Pose(id=self.me, tick=st.tick, t=st.t, x=st.x, y=st.y, theta=st.theta))

    def _next_state(self, after: int) -> RobotState | None:
        ib = self.inbox
        with ib.cond:
            while not self.role.stopping.is_set():
                if ib.state is not None and ib.state.tick > after:
                    return ib.state
                ib.cond.wait(0.2)
        return None

    def _await_inputs(self, st: RobotState) -> bool:
        """Lockstep: wait for pose(k) of every peer that could be within R_s (swarm.wire.cells)."""
        ib, k = self.inbox, st.tick
        with ib.cond:
            if k == 0:
                known = dict(self.starts)
            else:
                known = {j: (p.x, p.y) for j, p in ib.peers.items() if p.tick >= k - 1}
            need = must_wait(st.x, st.y, known, self.cfg.potential.R_s, self.v_max, self.cfg.run.dt)
            ib.expect(k, (j for j in need - ib.lost if j not in ib.peers or ib.peers[j].tick < k))
            return ib.wait(self.cfg.lockstep.deadline, self.role.stopping.is_set)

    def _control(self, st: RobotState, fresh: Callable[[Pose], bool]) -> None:
        """Eqs. (19)-(22) from the peers ``fresh`` keeps; publish cmd(k) and topology."""
        ib = self.inbox
        with ib.cond:
            peers = sorted((j, p) for j, p in ib.peers.items() if fresh(p) and j not in ib.lost)
            ref = ib.ref
        self.role.report_malformed(st.tick, st.t)
        faults: list[str] = []
        cmd = control_step(self.me, st.tick, st.t, (st.x, st.y, st.theta),
                           [j for j, _ in peers], [(p.x, p.y, p.theta) for _, p in peers],
                           None if ref is None else Reference.of(ref), self.law,
                           controller=self.controller, on_fault=faults.append,
                           peer_ticks=[p.tick for _, p in peers],
                           ref_tick=NO_PEER if ref is None else ref.tick)
        fault = faults[0] if faults else ""
        if fault and fault != self.fault:
            self.role.event(EventKind.CONTROLLER_FAULT, st.tick, st.t, peer=self.me,
                            detail=fault)
        self.fault = fault
        # Events and status before the command: the world's final clock follows the last
        # commands, so nothing of the run's last tick comes after it on the wire.
        self._topology_events(st, cmd.neighbours, cmd.collision)
        if cmd.stopped and not self.safety_stopped:
            self.role.event(EventKind.SAFETY_STOP, st.tick, st.t,
                            detail="no command keeps every [safety] constraint: stopped")
        self.safety_stopped = cmd.stopped
        self.cmd_pub.put(cmd)

    def _topology_events(self, st: RobotState, nbrs: list[int], collision: bool) -> None:
        old, new = set(self.neighbours), set(nbrs)
        for j in sorted(new - old):
            self.role.event(EventKind.PEER_JOIN, st.tick, st.t, peer=j)
        for j in sorted(old - new):
            self.role.event(EventKind.PEER_LEAVE, st.tick, st.t, peer=j)
        if collision:
            self.role.event(EventKind.COLLISION, st.tick, st.t)
        self.neighbours = nbrs
        if st.t >= self.next_status or st.tick == self.cfg.steps:
            self.next_status = st.t + _STATUS_EVERY
            self.publish_status(st)

    def publish_status(self, st: RobotState) -> None:
        self.status_tick = st.tick
        with self.inbox.cond:
            received = dict(self.inbox.received)
        self.status_pub.put(AgentStatus(
            id=self.me, zid=self.zid, tick=st.tick, t=st.t,
            cells=[StatusCell(cx=cx, cy=cy) for cx, cy in sorted(self.subs)],
            received=[PeerCount(id=j, count=n) for j, n in sorted(received.items())],
            neighbours=self.neighbours, malformed=self.role.malformed,
            missed_deadlines=self.missed))

    def _move(self, st: RobotState) -> None:
        self._resubscribe(self.cells.move(st.x, st.y))

    def run_lockstep(self) -> None:
        tick = -1
        while (st := self._next_state(tick)) is not None:
            tick = st.tick
            self._move(st)
            self._publish_pose(st)
            if not self._await_inputs(st):
                if self.role.stopping.is_set():
                    break
                self.missed += 1
                with self.inbox.cond:
                    late = sorted(self.inbox.awaiting)
                self.role.event(EventKind.MISSED_DEADLINE, st.tick, st.t,
                                detail=f"no pose from {late}" if late else "no leader reference")
            self._control(st, lambda p: p.tick == st.tick)
        last = self.inbox.state
        if tick >= 0 and last is not None and last.tick != self.status_tick:  # stopped early
            self.publish_status(last)

    def run_realtime(self) -> None:
        """Control at ``realtime.control_rate`` on the latest data. The agents' ticks are
        staggered (robot i's phase is its index modulo the world ticks per control period),
        so they do not all wake on the same world tick and queue behind each other."""
        rt = self.cfg.realtime
        every = self.cfg.control_period_ticks
        phase = self.cfg.robot_ids.index(self.me) % every
        self.inbox.wake_from = (-phase) % every
        tick = -1
        while (st := self._next_state(tick)) is not None:
            tick = st.tick
            if tick < self.inbox.wake_from:
                continue
            with self.inbox.cond:
                self.inbox.wake_from = tick + every - (tick + phase) % every
            self._move(st)
            self._publish_pose(st)
            self._control(st, lambda p: abs(st.t - p.t) <= rt.peer_timeout)
        if self.inbox.state is not None:
            self.publish_status(self.inbox.state)


def run_agent(role: Role, args: argparse.Namespace) -> int:
    try:
        controller = load_controller(role.cfg.controller)
    except ControllerError as err:
        print(f"error: agent {role.id}: {err}", file=sys.stderr)
        return 1
    agent = _Agent(role, controller)
    role.announce()
    if role.cfg.run.mode is Mode.LOCKSTEP:
        agent.run_lockstep()
    else:
        agent.run_realtime()
    return 0


def _check_id(cfg: Config, args: argparse.Namespace, _: ExitStack) -> str | None:
    return None if args.id in cfg.robot_ids else f"--id: robot {args.id} is not in {args.config}"


def main(argv: Sequence[str] | None = None) -> int:
    return role_main("agent", run_agent, argv, prepare=_check_id,
                     description="the agent role of one robot (--id)",
                     id_help="the robot this agent drives (an id of the config's [[robots]])",
                     tick_path=True)
