"""The leader process: integrates every virtual leader, eq. (1) with (u_rlv, ω_rlv).

Driven by the world's clock in both time modes: on WorldClock(k) it advances every leader
to tick k (the same :func:`swarm.kinematics.integrate` call per tick as ``swarm sim``) and
publishes each one's LeaderRef(k) to the robot that tracks it.
"""

from __future__ import annotations

import queue

import zenoh

from bus.role import Role
from swarm.kinematics import integrate
from swarm.messages import EventKind, LeaderRef, MessageError, WorldClock, decode
from swarm.sim import initial_leaders

__all__ = ["run_leader"]


def run_leader(role: Role) -> int:
    cfg, keys = role.cfg, role.keys
    lvs = sorted(cfg.leaders, key=lambda lv: lv.id)
    poses, lu, lw = initial_leaders(cfg)
    pubs = [role.publisher(keys.ref(lv.id)) for lv in lvs]
    clock: queue.SimpleQueue[WorldClock | str] = queue.SimpleQueue()

    def on_clock(sample: zenoh.Sample) -> None:
        try:
            clock.put(decode(WorldClock, sample.payload.to_bytes(), str(sample.key_expr)))
        except MessageError as err:
            clock.put(str(err))

    sub = role.session.declare_subscriber(keys.clock, on_clock)
    role.announce()
    tick = 0
    while not role.stopping.is_set():
        try:
            msg = clock.get(timeout=0.2)
        except queue.Empty:
            continue
        if isinstance(msg, str):
            role.event(EventKind.MALFORMED, tick, tick * cfg.run.dt, detail=msg)
            continue
        if msg.tick < tick:
            continue
        while tick < msg.tick:
            poses = integrate(poses, lu, lw, cfg.run.dt)
            tick += 1
        for m, lv in enumerate(lvs):
            x, y, th = poses[m].tolist()
            pubs[m].put(LeaderRef(id=lv.id, follower=lv.follower, tick=tick, t=msg.t, x=x, y=y,
                                  theta=th, u=lv.u, omega=lv.omega).encode())
    sub.undeclare()
    return 0
