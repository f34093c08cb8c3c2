"""The world's tick protocol: time, membership and commands, around a :class:`Plant`.

It publishes to each robot only that robot's own pose (its motion-capture reading) and takes
wheel speeds back, so real hardware can stand in for the simulated plant on the same keys. A
robot whose agent is gone (liveliness token lost) or whose command is stale is stopped (zero
wheels).

- lockstep: the world is the clock. Tick k: WorldClock(k), RobotState(k) to every live
  robot, then wait for every live robot's cmd(k) (a miss after ``lockstep.deadline`` wall
  seconds is counted, published as an Event, and that robot stands still for the tick;
  after ``lockstep.max_missed`` in a row it is no longer waited for until it speaks again).
- realtime: ticks paced by the wall clock (``realtime.time_scale`` sim s per wall s), each
  stepping the plant with the latest command; a command older than ``realtime.cmd_timeout``
  stops it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable

import numpy as np

from bus.barrier import TickBarrier
from bus.role import Publisher, Role
from swarm.config.obstacles import gap
from swarm.sim.trajectory import TrajectoryBuilder
from swarm.wire.messages import EventKind, LeaderRef, RobotState, TruePose, WheelCommand, WorldClock

from .plants.base import Plant

__all__ = ["TickServer"]


class _Inbox(TickBarrier):
    """What the callbacks store, under one lock. In lockstep the loop is woken once per
    tick, when the last awaited command (or the loss of its robot) arrives."""

    def __init__(self) -> None:
        super().__init__()
        self.cmds: dict[int, WheelCommand] = {}
        self.members: list[tuple[int, bool]] = []
        """Agent tokens come and gone, in arrival order: (robot, alive)."""
        self.lost: set[int] = set()
        """Robots whose token is gone now (not waited for even before the loop sees it)."""
        self.refs: list[LeaderRef] = []
        """Leader references heard since the loop last took them (when keeping the run)."""
        self.refs_awaited: int | None = None
        """The tick whose references the loop waits for (the last); otherwise a reference
        wakes nobody."""

    def on_ref(self, msg: LeaderRef) -> None:
        with self.cond:
            self.refs.append(msg)
            if msg.tick == self.refs_awaited:
                self.cond.notify()

    def on_cmd(self, msg: WheelCommand) -> None:
        with self.cond:
            self.cmds[msg.id] = msg
            self.arrived(msg.id, msg.tick)

    def on_alive(self, robot: int, alive: bool) -> None:
        with self.cond:
            self.members.append((robot, alive))
            if alive:
                self.lost.discard(robot)
                return
            self.lost.add(robot)
            self.gone(robot)


class TickServer:
    """Runs a plant under the tick protocol, on a role's keys.

    ``awaited``: the liveliness tokens (besides every robot's agent) to wait for before
    tick 0, e.g. the recorder's and the leader's. ``record``: keep the run's states, the
    commands taken and the leaders' references heard (when no recorder keeps them).
    ``truth``: what the plant logs of each tick besides the readings (the true poses of a
    ``[realism]`` run).
    """

    def __init__(self, role: Role, plant: Plant, awaited: set[str],
                 record: TrajectoryBuilder | None = None,
                 truth: Callable[[], list[TruePose]] | None = None) -> None:
        self.role, self.cfg, self.keys, self.plant = role, role.cfg, role.keys, plant
        self.ids = role.cfg.robot_ids
        self.row = {rid: k for k, rid in enumerate(self.ids)}
        self.wheels = np.zeros((len(self.ids), 2))
        self.live: set[int] = set()
        self.silent: set[int] = set()
        """lockstep: live robots not waited for (see :meth:`_apply_lockstep`)."""
        self.missed: dict[int, int] = {}
        """lockstep: deadlines missed in a row, per robot."""
        self.inbox = _Inbox()
        self.awaited = awaited
        self.record = record
        self.state_pubs: dict[int, Publisher[RobotState]] = {
            i: role.publisher(self.keys.state(i)) for i in self.ids}
        self.truth = truth
        self.truth_pubs: dict[int, Publisher[TruePose]] = {} if truth is None else {
            i: role.publisher(self.keys.truth(i)) for i in self.ids}
        self.clock_pub: Publisher[WorldClock] = role.publisher(self.keys.clock)
        self.inside: set[int] = set()
        """Robots whose centre is inside an obstacle now."""
        # Tokens lost while starting up are stored too, and handled at tick 0.
        self._keep = [
            role.subscribe(self.keys.cmd("*"), WheelCommand, self.inbox.on_cmd),
            role.watch("agent", self.inbox.on_alive),
        ]
        if record is not None:
            # One subscription per leader: the access rules grant the world each leader's key,
            # and a router refuses a wildcard subscription its rules do not cover.
            self._keep += [role.subscribe(self.keys.ref(lv.id), LeaderRef, self.inbox.on_ref)
                           for lv in role.cfg.leaders]

    def wait_for_members(self, timeout: float) -> bool:
        """Start only when every agent and every awaited role is live (liveliness tokens)."""
        want = {self.keys.alive("agent", i) for i in self.ids} | self.awaited
        if not self.role.await_members(want, timeout):
            return False
        self.live = set(self.ids)
        with self.inbox.cond:  # the tokens seen so far are the start, not rejoins
            self.inbox.members = [(r, False) for r in sorted(self.inbox.lost)]
        return True

    def _publish(self, tick: int) -> None:
        t = tick * self.cfg.run.dt
        self.clock_pub.put(WorldClock(tick=tick, t=t, live=sorted(self.live)))
        poses = self.plant.poses()
        for i in sorted(self.live):
            x, y, th = poses[self.row[i]].tolist()
            state = RobotState(id=i, tick=tick, t=t, x=x, y=y, theta=th)
            self.state_pubs[i].put(state)
            if self.record is not None:
                self.record.add(state)
        xy = {i: (float(poses[self.row[i], 0]), float(poses[self.row[i], 1])) for i in self.live}
        for truth in [] if self.truth is None else self.truth():
            if truth.id in self.live:
                self.truth_pubs[truth.id].put(truth)
                xy[truth.id] = (truth.x, truth.y)
                if self.record is not None:
                    self.record.add(truth)
        if self.cfg.obstacles:
            self._contacts(tick, t, xy)

    def _contacts(self, tick: int, t: float, xy: dict[int, tuple[float, float]]) -> None:
        """An ``obstacle_contact`` event when a robot's centre (its truth, where the world
        knows it) enters an obstacle."""
        for i, (x, y) in sorted(xy.items()):
            hit = next((k for k, ob in enumerate(self.cfg.obstacles)
                        if gap(x, y, ob.segment) <= ob.radius), None)
            if hit is None:
                self.inside.discard(i)
            elif i not in self.inside:
                self.inside.add(i)
                self.role.event(EventKind.OBSTACLE_CONTACT, tick, t, peer=i,
                                detail=f"its centre is inside obstacles[{hit}]")

    def _publish_final(self) -> None:
        """The end marker: a recorder that sees it knows it has heard the whole run."""
        k = self.cfg.steps
        self.clock_pub.put(WorldClock(tick=k, t=k * self.cfg.run.dt, live=sorted(self.live),
                                      final=True))

    def _take(self, tick: int) -> dict[int, WheelCommand]:
        """Report what the callbacks stored since last time; the latest command per robot."""
        t = tick * self.cfg.run.dt
        with self.inbox.cond:
            cmds = dict(self.inbox.cmds)
            gone = sorted(self.inbox.lost & self.live)
        self._record(cmds.values())
        self.role.report_malformed(tick, t)
        for robot in gone:  # lost during this tick: stopped now (a return waits a tick)
            self._lose(robot, tick)
        return {i: c for i, c in cmds.items() if i in self.live}

    def _record(self, cmds: Iterable[WheelCommand]) -> None:
        """Keeping the run: the references heard since last time, and the commands taken."""
        if self.record is None:
            return
        with self.inbox.cond:
            refs, self.inbox.refs = self.inbox.refs, []
        for msg in [*refs, *cmds]:
            self.record.add(msg)

    def _lose(self, robot: int, tick: int) -> None:
        self.live.discard(robot)
        self.wheels[self.row[robot]] = 0.0
        self.role.event(EventKind.ROBOT_LOST, tick, tick * self.cfg.run.dt, peer=robot,
                        detail="agent liveliness token lost; robot stopped")

    def _membership(self, tick: int) -> None:
        """At the start of a tick, the agents' tokens come and gone since the last, in order.
        A robot whose token is gone is stopped and no longer served; one whose token is back
        (a restart, a healed partition) is served again from this tick on — in lockstep
        waited for from this tick on; its agent picks up from the state it is sent."""
        with self.inbox.cond:
            changes, self.inbox.members = self.inbox.members, []
        for robot, alive in changes:
            if robot not in self.row or alive == (robot in self.live):
                continue
            if alive:
                self.live.add(robot)
                self.silent.discard(robot)
                self.missed[robot] = 0
                self.role.event(EventKind.ROBOT_REJOINED, tick, tick * self.cfg.run.dt,
                                peer=robot, detail="agent liveliness token back; served again")
            else:
                self._lose(robot, tick)

    def _apply_lockstep(self, i: int, k: int, cmd: WheelCommand | None) -> None:
        """cmd(k) drives robot i from k to k+1; without one it stands still. After
        ``max_missed`` misses in a row it is *silent*: not waited for (a hung agent costs the
        run ``max_missed`` deadlines, not one every tick) until a command of it arrives
        again — of this tick or the one before (it was late)."""
        t, lock = k * self.cfg.run.dt, self.cfg.lockstep
        row = self.row[i]
        if cmd is not None and cmd.tick == k:
            self.wheels[row] = (cmd.w_left, cmd.w_right)
            self.missed[i] = 0
        else:
            self.wheels[row] = 0.0
            if i not in self.silent:
                self.missed[i] = self.missed.get(i, 0) + 1
                self.role.event(EventKind.MISSED_DEADLINE, k, t, peer=i,
                                detail=f"no command within {lock.deadline:g} s; robot stopped")
                if self.missed[i] >= lock.max_missed:
                    self.silent.add(i)
                    self.role.event(EventKind.UNRESPONSIVE, k, t, peer=i, detail=(
                        f"{lock.max_missed} deadlines missed in a row; no longer waited for"))
        if i in self.silent and cmd is not None and cmd.tick >= k - 1:
            self.silent.discard(i)
            self.missed[i] = 0
            self.role.event(EventKind.RESPONSIVE, k, t, peer=i,
                            detail="its commands arrive again; waited for from the next tick")

    def run_lockstep(self) -> None:
        """Ticks 0..steps-1 step the plant; at tick ``steps`` the world still waits for every
        command, so everything computed from the last states (the leaders' last references
        too) is on the wire before the final clock."""
        deadline, ib = self.cfg.lockstep.deadline, self.inbox
        for k in range(self.cfg.steps + 1):
            if self.role.stopping.is_set():
                return
            self._membership(k)
            with ib.cond:
                ib.expect(k, self.live - ib.lost - self.silent)
            self._publish(k)
            with ib.cond:
                ib.wait(deadline, self.role.stopping.is_set)
            cmds = self._take(k)
            for i in sorted(self.live):
                self._apply_lockstep(i, k, cmds.get(i))
            if k < self.cfg.steps:
                self.plant.step(self.wheels)
        self._await_last_refs()
        self._publish_final()

    def _await_last_refs(self) -> None:
        """Keeping the run: the leaders' references of the last tick (each was routed here
        before its follower's last command, but its callback may still be running)."""
        record = self.record
        if record is None:
            return
        k, want = self.cfg.steps, {lv.id for lv in self.cfg.leaders}

        def heard() -> bool:
            got = set(record.refs.get(k, {})) | {r.id for r in self.inbox.refs if r.tick == k}
            return want <= got or self.role.stopping.is_set()

        with self.inbox.cond:
            self.inbox.refs_awaited = k
            self.inbox.cond.wait_for(heard, timeout=self.cfg.lockstep.deadline)
        self._record(())

    def run_realtime(self) -> None:
        """A command is stale when the state it was computed from is older than cmd_timeout."""
        rt, dt = self.cfg.realtime, self.cfg.run.dt
        wall_dt = dt / rt.time_scale
        stale: set[int] = set()
        start = time.monotonic()
        for k in range(self.cfg.steps):
            if self.role.stopping.is_set():
                return
            t = k * dt
            self._membership(k)
            self._publish(k)
            cmds = self._take(k)
            for i in sorted(self.live):
                cmd = cmds.get(i)
                if cmd is not None and 0.0 <= t - cmd.t <= rt.cmd_timeout:
                    self.wheels[self.row[i]] = (cmd.w_left, cmd.w_right)
                    stale.discard(i)
                elif t > rt.cmd_timeout and i not in stale:
                    stale.add(i)
                    self.wheels[self.row[i]] = 0.0
                    self.role.event(EventKind.STALE_COMMAND, k, t, peer=i,
                                    detail=f"no command for {rt.cmd_timeout:g} s; robot stopped")
            self.plant.step(self.wheels)
            wait = start + (k + 1) * wall_dt - time.monotonic()
            if wait > 0:
                time.sleep(wait)  # pacing to the wall clock is the point of realtime mode
        self._publish(self.cfg.steps)
        self._record(())
        self._publish_final()
