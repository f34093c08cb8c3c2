"""``swarm sim``: the closed loop of every robot in one process, synchronous.

Two paths, one law. The exact path (``simulate(cfg, exact=True)``, ``swarm sim --exact``)
calls the same functions as the distributed roles — :func:`swarm.law.control.control_step` per
robot (peers in id order), the world's :class:`swarm.sim.robots.Robots` for the robots and
:func:`swarm.law.paths.references` for the virtual leaders — so a lockstep run of the
processes reproduces it bit for bit: it is the reference. The default path,
:func:`swarm.sim.fast.simulate_fast`, runs those same functions compiled, over a spatial
neighbour search, its neighbour sums exactly ``math.fsum``'s: it equals the exact path to the
bit on any CPU, tens to hundreds of times faster (``bench/sim_speed.py``). A user's controller
(``[controller]``) runs on the per-robot path: it is its author's Python, called as every
agent calls it.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

import numpy as np
from tqdm import tqdm

from swarm.config.model import Config
from swarm.config.starts import initial_poses
from swarm.law.control import Reference, control_step
from swarm.law.controller import load_controller
from swarm.law.params import LawParams
from swarm.sim.fast import simulate_fast
from swarm.sim.references import leader_references
from swarm.sim.robots import Robots
from swarm.sim.trajectory import Trajectory, verdict_of

__all__ = ["Faults", "sim_path", "simulate", "simulate_exact"]


Faults = Callable[[int, int, str], None]
"""Told (robot id, tick, what) of each command a user controller's fault made a stop."""


def sim_path(cfg: Config, exact: bool) -> str:
    """Which path :func:`simulate` takes, in words: a user controller runs on the per-robot
    path (it is the user's Python, not compiled)."""
    if cfg.controller is not None:
        return f"per-robot path: controller {cfg.controller.function} is not compiled"
    return "exact per-robot path" if exact else "compiled path (numba)"


def simulate(cfg: Config, *, progress: bool = False, exact: bool = False,
             on_fault: Faults | None = None) -> Trajectory:
    """The run of ``cfg``: the compiled fast loop by default, the per-robot reference with
    ``exact`` or with a user controller (:func:`sim_path`; its faults told to ``on_fault``;
    :class:`swarm.law.controller.ControllerError` if it cannot be loaded)."""
    law = LawParams.of(cfg)
    if exact or cfg.controller is not None:
        return simulate_exact(cfg, law, progress=progress, on_fault=on_fault)
    ids = cfg.robot_ids
    lvs = sorted(cfg.leaders, key=lambda lv: lv.id)
    rows = np.array([ids.index(lv.follower) for lv in lvs], dtype=np.int64)
    return simulate_fast(cfg, law, initial_poses(cfg), *leader_references(cfg), rows,
                         progress=progress)


def simulate_exact(cfg: Config, law: LawParams, *, progress: bool = False,
                   on_fault: Faults | None = None) -> Trajectory:
    """The reference: :func:`swarm.law.control.control_step` per robot, as every agent runs it,
    with ``law`` (``LawParams.of(cfg)``) and the config's controller."""
    controller = load_controller(cfg.controller)
    ids = cfg.robot_ids
    n, steps, dt = len(ids), cfg.steps, cfg.run.dt
    lvs = sorted(cfg.leaders, key=lambda lv: lv.id)
    follower_row = {ids.index(lv.follower): k for k, lv in enumerate(lvs)}

    robots = Robots(cfg, law)
    poses = np.empty((steps + 1, n, 3))
    sensed = np.empty((steps + 1, n, 3))
    poses[0], sensed[0] = robots.truth, robots.sensed()
    leaders, lu, lw = leader_references(cfg)
    u_applied = np.empty((steps, n))
    w_applied = np.empty((steps, n))
    wl, wr = np.empty(n), np.empty(n)
    verdicts = np.zeros((steps, n), dtype=np.int8)
    # Candidate peers for the exact d < R_s test inside robot_command: a superset, cheap.
    reach2 = (cfg.potential.R_s * 1.01) ** 2
    id_arr = np.array(ids)

    for k in tqdm(range(steps), desc="sim", unit="tick", disable=not progress, leave=False):
        q = sensed[k]
        xy = q[:, :2]
        d2 = ((xy[:, None, :] - xy[None, :, :]) ** 2).sum(axis=-1)
        np.fill_diagonal(d2, np.inf)
        t = k * dt
        for i in range(n):
            row = follower_row.get(i)
            ref = None
            if row is not None:
                x, y, th = leaders[k, row].tolist()
                ref = Reference(x, y, th, float(lu[k, row]), float(lw[k, row]))
            x, y, th = q[i].tolist()
            near = d2[i] < reach2
            told = None if on_fault is None else partial(on_fault, ids[i], k)
            cmd = control_step(ids[i], k, t, (x, y, th), id_arr[near].tolist(),
                               q[near].tolist(), ref, law, controller=controller,
                               on_fault=told)
            wl[i], wr[i] = cmd.w_left, cmd.w_right
            verdicts[k, i] = verdict_of(cmd)
        robots.step(wl, wr)
        poses[k + 1], sensed[k + 1] = robots.truth, robots.sensed()
        u_applied[k], w_applied[k] = robots.applied.T

    return Trajectory.of_run(cfg, poses, u_applied, w_applied, leaders, sensed, verdicts)
