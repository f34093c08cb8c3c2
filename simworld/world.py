"""The world process: ground truth for every robot, eq. (1) integrated with the latest wheels.

It publishes to each robot only that robot's own pose (its motion-capture reading) and takes
wheel speeds back, so real hardware can stand in for it on the same keys. A robot whose
agent is gone (liveliness token lost) or whose command is stale is stopped (zero wheels).

- lockstep: the world is the clock. Tick k: WorldClock(k), RobotState(k) to every live
  robot, then wait for every live robot's cmd(k) (a miss after ``lockstep.deadline`` wall
  seconds is counted, published as an Event, and that robot stands still for the tick).
- realtime: ticks paced by the wall clock (``realtime.time_scale`` sim s per wall s), each
  integrating the latest command; a command older than ``realtime.cmd_timeout`` stops it.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import zenoh

from bus.role import Role
from bus.session import await_tokens
from swarm.config import Mode
from swarm.keys import Keys
from swarm.messages import EventKind, MessageError, RobotState, WheelCommand, WorldClock, decode
from swarm.physics import step_robots
from swarm.sim import initial_poses

__all__ = ["run_world"]


class _Inbox:
    """What the callbacks store, under one lock. In lockstep the loop is woken once per
    tick, when the last awaited command (or the loss of its robot) arrives."""

    def __init__(self, ids: list[int]) -> None:
        self.ids = set(ids)
        self.cond = threading.Condition()
        self.cmds: dict[int, WheelCommand] = {}
        self.bad: list[str] = []
        self.lost: list[int] = []
        self.await_tick = -1
        self.awaiting: set[int] = set()

    def on_cmd(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        try:
            msg = decode(WheelCommand, sample.payload.to_bytes(), key)
        except MessageError as err:
            with self.cond:
                self.bad.append(str(err))
            return
        with self.cond:
            if msg.id not in self.ids or Keys.id_after(key, "robot") != msg.id:
                self.bad.append(f"{key}: command for unknown or mismatched robot {msg.id}")
                return
            self.cmds[msg.id] = msg
            if msg.tick >= self.await_tick and msg.id in self.awaiting:
                self.awaiting.discard(msg.id)
                if not self.awaiting:
                    self.cond.notify()

    def on_alive(self, sample: zenoh.Sample) -> None:
        if sample.kind != zenoh.SampleKind.DELETE:
            return
        with self.cond:
            robot = Keys.last_chunk_int(str(sample.key_expr))
            self.lost.append(robot)
            self.awaiting.discard(robot)
            if not self.awaiting:
                self.cond.notify()


class _World:
    def __init__(self, role: Role, await_roles: list[str]) -> None:
        self.role, self.cfg, self.keys = role, role.cfg, role.keys
        self.ids = role.cfg.robot_ids
        self.row = {rid: k for k, rid in enumerate(self.ids)}
        self.poses = initial_poses(self.cfg)
        self.wheels = np.zeros((len(self.ids), 2))
        self.live: set[int] = set()
        self.inbox = _Inbox(self.ids)
        self.await_roles = await_roles
        s = role.session
        self.state_pubs = {i: role.publisher(self.keys.state(i)) for i in self.ids}
        self.clock_pub = role.publisher(self.keys.clock)
        # Tokens lost while starting up are stored too, and handled at tick 0.
        self._keep = [
            s.declare_subscriber(self.keys.cmd("*"), self.inbox.on_cmd),
            s.liveliness().declare_subscriber(self.keys.alive_all("agent"), self.inbox.on_alive),
        ]

    def wait_for_members(self, timeout: float) -> bool:
        """Start only when every agent and every awaited role is live (liveliness tokens)."""
        want = {self.keys.alive("agent", i) for i in self.ids}
        want |= {self.keys.alive(r, 0) for r in self.await_roles}
        if not await_tokens(self.role.session, f"{self.keys.root}/alive/**", want, timeout,
                            self.role.stopping.is_set):
            return False
        self.live = set(self.ids)
        return True

    def _publish(self, tick: int) -> None:
        t = tick * self.cfg.run.dt
        self.clock_pub.put(WorldClock(tick=tick, t=t, live=sorted(self.live)).encode())
        for i in sorted(self.live):
            x, y, th = self.poses[self.row[i]].tolist()
            self.state_pubs[i].put(RobotState(id=i, tick=tick, t=t, x=x, y=y, theta=th).encode())

    def _publish_final(self) -> None:
        """The end marker: a recorder that sees it knows it has heard the whole run."""
        k = self.cfg.steps
        self.clock_pub.put(WorldClock(tick=k, t=k * self.cfg.run.dt, live=sorted(self.live),
                                      final=True).encode())

    def _take(self, tick: int) -> dict[int, WheelCommand]:
        """Report what the callbacks stored since last time; the latest command per robot."""
        t = tick * self.cfg.run.dt
        ib = self.inbox
        with ib.cond:
            bad, ib.bad = ib.bad, []
            lost, ib.lost = ib.lost, []
            cmds = dict(ib.cmds)
        for why in bad:
            self.role.event(EventKind.MALFORMED, tick, t, detail=why)
        for robot in lost:
            if robot in self.live:
                self.live.discard(robot)
                self.wheels[self.row[robot]] = 0.0
                self.role.event(EventKind.ROBOT_LOST, tick, t, peer=robot,
                                detail="agent liveliness token lost; robot stopped")
        return {i: c for i, c in cmds.items() if i in self.live}

    def _step(self) -> None:
        self.poses, _, _ = step_robots(self.poses, self.wheels[:, 0], self.wheels[:, 1], self.cfg)

    def run_lockstep(self) -> None:
        """Ticks 0..steps-1 integrate; at tick ``steps`` the world still waits for every
        command, so everything computed from the last states (the leaders' last references
        too) is on the wire before the final clock."""
        deadline, ib = self.cfg.lockstep.deadline, self.inbox
        for k in range(self.cfg.steps + 1):
            if self.role.stopping.is_set():
                return
            with ib.cond:
                ib.await_tick = k
                ib.awaiting = set(self.live) - set(ib.lost)
            self._publish(k)
            until = time.monotonic() + deadline
            with ib.cond:
                while ib.awaiting and not self.role.stopping.is_set():
                    left = until - time.monotonic()
                    if left <= 0:
                        break
                    ib.cond.wait(min(left, 0.2))
            cmds = self._take(k)
            for i in sorted(self.live):
                cmd = cmds.get(i)
                if cmd is not None and cmd.tick == k:
                    self.wheels[self.row[i]] = (cmd.w_left, cmd.w_right)
                else:
                    self.wheels[self.row[i]] = 0.0
                    self.role.event(EventKind.MISSED_DEADLINE, k, k * self.cfg.run.dt, peer=i,
                                    detail=f"no command within {deadline:g} s; robot stopped")
            if k < self.cfg.steps:
                self._step()
        self._publish_final()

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
            self._publish(k)
            cmds = self._take(k)
            for i in sorted(self.live):
                cmd = cmds.get(i)
                if cmd is not None and t - cmd.t <= rt.cmd_timeout:
                    self.wheels[self.row[i]] = (cmd.w_left, cmd.w_right)
                    stale.discard(i)
                elif t > rt.cmd_timeout and i not in stale:
                    stale.add(i)
                    self.wheels[self.row[i]] = 0.0
                    self.role.event(EventKind.STALE_COMMAND, k, t, peer=i,
                                    detail=f"no command for {rt.cmd_timeout:g} s; robot stopped")
            self._step()
            wait = start + (k + 1) * wall_dt - time.monotonic()
            if wait > 0:
                time.sleep(wait)  # pacing to the wall clock is the point of realtime mode
        self._publish(self.cfg.steps)
        self._publish_final()


def run_world(role: Role, await_roles: list[str], startup_timeout: float) -> int:
    world = _World(role, await_roles)
    role.announce()
    if not world.wait_for_members(startup_timeout):
        if role.stopping.is_set():
            return 0
        print(f"error: world: not every role was live within {startup_timeout:g} s")
        return 1
    if role.cfg.run.mode is Mode.LOCKSTEP:
        world.run_lockstep()
    else:
        world.run_realtime()
    return 0
