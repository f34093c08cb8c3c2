"""The leader process: drives every virtual leader on its path.

Driven by the world's clock in both time modes: on WorldClock(k) it advances every leader
to tick k (:func:`swarm.law.paths.references`, the function both sims' references are made
by; a steered leader by :func:`swarm.law.paths.steered` and :mod:`leader.steer`) and
publishes each one's LeaderRef(k), pose and (u_rlv, ω_rlv), to the robot that tracks it. The
world's final clock is its end marker, not a tick: nothing answers it, so nothing of the run
follows it on the wire.
"""

from __future__ import annotations

import argparse
import contextlib
import queue
import sys
from collections.abc import Iterator, Sequence

from bus.args import role_main
from bus.role import Publisher, Role
from bus.ros2.graph import Graph
from bus.session import SessionError
from swarm.law.control import Reference
from swarm.law.paths import courses, references, steered
from swarm.wire.messages import LeaderRef, WorldClock

from .steer import Joystick, open_node

__all__ = ["main", "run_leader"]


def run_leader(role: Role, args: argparse.Namespace) -> int:
    cfg = role.cfg
    with contextlib.ExitStack() as stack:
        drives = []
        graph = Graph()
        node = None
        for course in courses(cfg):
            if course.steer is None:
                drives.append(references(course, cfg.run.dt))
                continue
            if node is None:  # one node for every steered leader
                try:
                    node = stack.enter_context(open_node(cfg, graph))
                except SessionError as err:
                    print(f"error: {role.name}: the ROS 2 router: {err}", file=sys.stderr)
                    return 1
            pad = Joystick(cfg, course.steer, node, graph)
            drives.append(steered(course.start, cfg.run.dt, pad.velocity))
        return _drive(role, drives)


def _drive(role: Role, drives: list[Iterator[Reference]]) -> int:
    """Each leader's reference of every tick of the world's clock, published."""
    cfg, keys = role.cfg, role.keys
    lvs = sorted(cfg.leaders, key=lambda lv: lv.id)
    refs = [next(d) for d in drives]
    pubs: list[Publisher[LeaderRef]] = [role.publisher(keys.ref(lv.id)) for lv in lvs]
    clock: queue.SimpleQueue[WorldClock] = queue.SimpleQueue()
    sub = role.subscribe(keys.clock, WorldClock, clock.put)
    role.announce()
    tick = 0
    while not role.stopping.is_set():
        try:
            msg = clock.get(timeout=0.2)
        except queue.Empty:
            continue
        role.report_malformed(tick, tick * cfg.run.dt)
        if msg.tick < tick or msg.final:
            continue  # the final clock marks the run's end; its tick was answered already
        while tick < msg.tick:
            refs = [next(d) for d in drives]
            tick += 1
        for m, lv in enumerate(lvs):
            r = refs[m]
            pubs[m].put(LeaderRef(id=lv.id, follower=lv.follower, tick=tick, t=msg.t, x=r.x,
                                  y=r.y, theta=r.theta, u=r.u, omega=r.omega))
    sub.undeclare()
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return role_main("leader", run_leader, argv, description=(
        "the leader role: publishes every virtual leader's reference"), tick_path=True)
