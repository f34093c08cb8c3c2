"""The wire messages a lockstep run would publish, made from a single-process trajectory.

For the tests of the recorder and the log tools without the runtime: per tick k, the world's
clock and states, the leader's references, every agent's pose (under its spatial cell) and
command. Commands are recomputed with :func:`swarm.law.control.control_step` on the tick's poses,
as :func:`swarm.sim.run.simulate` does, so they are exactly what the agents of a lockstep run of
the same config send.
"""

from __future__ import annotations

from collections.abc import Iterator

from swarm.law.control import Reference, control_step
from swarm.law.controller import load_controller
from swarm.law.params import LawParams
from swarm.sim.references import leader_references
from swarm.sim.trajectory import Trajectory
from swarm.wire.cells import cell_of, cell_size
from swarm.wire.keys import TOPICS
from swarm.wire.messages import LeaderRef, Message, Pose, RobotState, WorldClock

__all__ = ["runtime_messages"]


def runtime_messages(traj: Trajectory) -> Iterator[tuple[str, Message]]:
    """(key relative to the run root, message) in the order a lockstep tick publishes them."""
    cfg = traj.config
    law = LawParams.of(cfg)
    controller = load_controller(cfg.controller)
    ids = [int(i) for i in traj.robot_ids]
    lids = [int(i) for i in traj.leader_ids]
    follower_row = {ids.index(int(f)): m for m, f in enumerate(traj.followers)}
    lvs = {lv.id: lv for lv in cfg.leaders}
    cell = cell_size(cfg.potential.R_s, cfg.robot.max_speed, cfg.run.dt)
    steps = len(traj.t) - 1
    _, lu, lw = leader_references(cfg, steps)
    for k in range(steps + 1):
        t = float(traj.t[k])
        q = traj.poses[k]
        yield TOPICS.clock, WorldClock(tick=k, t=t, live=ids)
        for col, i in enumerate(ids):
            x, y, th = (float(v) for v in q[col])
            yield TOPICS.state(i), RobotState(id=i, tick=k, t=t, x=x, y=y, theta=th)
        for m, lid in enumerate(lids):
            x, y, th = (float(v) for v in traj.leaders[k, m])
            lv = lvs[lid]
            yield TOPICS.ref(lid), LeaderRef(id=lid, follower=lv.follower, tick=k, t=t, x=x, y=y,
                                             theta=th, u=float(lu[k, m]), omega=float(lw[k, m]))
        for col, i in enumerate(ids):
            x, y, th = (float(v) for v in q[col])
            yield TOPICS.pose(cell_of(x, y, cell), i), Pose(id=i, tick=k, t=t, x=x, y=y, theta=th)
        if k == steps:
            break
        for col, i in enumerate(ids):
            others = [c for c in range(len(ids)) if c != col]
            m_row = follower_row.get(col)
            ref = None
            if m_row is not None:
                lx, ly, lth = (float(v) for v in traj.leaders[k, m_row])
                ref = Reference(lx, ly, lth, float(lu[k, m_row]), float(lw[k, m_row]))
            x, y, th = (float(v) for v in q[col])
            yield TOPICS.cmd(i), control_step(
                i, k, t, (x, y, th), [ids[c] for c in others],
                q[others].tolist(), ref, law, controller=controller,
                peer_ticks=[k] * len(others), ref_tick=k)
