"""The checks no single field can make: the relations between a config's tables that §6 and
Definition 1 require (``physics_problems``, one line each), and what a valid config does
that the paper does not guarantee (``config_warnings``)."""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING, Any

from swarm.config.basics import MAX_TICKS, Mode, metres_per_unit
from swarm.config.controller import controller_problems
from swarm.config.faults import fault_problems
from swarm.config.obstacles import obstacle_problems
from swarm.config.paths import default_turn_rate, path_problems, plan_of, top_speed
from swarm.config.realism import realism_problems
from swarm.config.ros2 import PlantKind, ros2_problems
from swarm.config.safety import safety_problems, start_margins
from swarm.config.spacing import starts_within
from swarm.wire.messages import LIMIT

if TYPE_CHECKING:
    from swarm.config.model import Config, LeaderConfig

__all__ = ["config_warnings", "physics_problems"]

# Two leaders' offset must equal r_d (§6.2); a relative tolerance absorbs decimal rounding.
_OFFSET_RTOL = 1e-6


def physics_problems(cfg: Config) -> list[str]:
    """Checks no single field can make: the relations §6 and Definition 1 require."""
    problems: list[str] = []
    if metres_per_unit(cfg.run.length_unit) is None:
        problems.append(f"run.length_unit: {cfg.run.length_unit!r} is not a length unit the "
                        "log can put Foxglove's 3D channels in metres from (one of m, cm, mm, "
                        "um, dm, km, in, ft, or their names)")
    if cfg.run.dt > cfg.run.duration:
        problems.append(f"run.dt: {cfg.run.dt:g} is longer than run.duration "
                        f"({cfg.run.duration:g}): the run would have no tick")
    ticks = cfg.run.duration / cfg.run.dt
    if ticks > MAX_TICKS:
        problems.append(f"run.duration / run.dt: {cfg.run.duration:g} / {cfg.run.dt:g} = "
                        f"{ticks:.3g} ticks, more than a run may have ({MAX_TICKS:,})")
    else:
        problems += _reach_problems(cfg)
    pot = cfg.potential
    if not pot.c < pot.r_d:
        problems.append(f"potential.c: must be < r_d (c = {pot.c}, r_d = {pot.r_d})")
    if not pot.r_d < pot.R_s:
        problems.append(f"potential.r_d: must be < R_s (r_d = {pot.r_d}, R_s = {pot.R_s})")

    ids = [r.id for r in cfg.robots]
    for rid in sorted({i for i in ids if ids.count(i) > 1}):
        problems.append(f"robots: id {rid} is used {ids.count(rid)} times")
    lids = [lv.id for lv in cfg.leaders]
    for lid in sorted({i for i in lids if lids.count(i) > 1}):
        problems.append(f"leaders: id {lid} is used {lids.count(lid)} times")

    followers: dict[int, int] = {}
    for k, lv in enumerate(cfg.leaders):
        if lv.follower not in ids:
            problems.append(f"leaders[{k}].follower: robot {lv.follower} does not exist")
        elif lv.follower in followers:
            problems.append(
                f"leaders[{k}].follower: robot {lv.follower} already follows leader "
                f"{followers[lv.follower]}"
            )
        else:
            followers[lv.follower] = lv.id
        problems += path_problems(
            f"leaders[{k}]", lv.start, lv.u, lv.omega, lv.segments, lv.waypoints, lv.lemniscate,
            lv.steer, r=cfg.robot.wheel_radius, axle=cfg.robot.axle_length,
            limit=cfg.robot.max_wheel_speed, dt=cfg.run.dt, duration=cfg.run.duration,
            realtime=cfg.run.mode is Mode.REALTIME)

    problems += fault_problems(cfg.faults, set(cfg.robot_ids), cfg.run.duration)
    problems += [] if cfg.controller is None else controller_problems(cfg.controller)
    problems += realism_problems(cfg.realism, lockstep=cfg.run.mode is Mode.LOCKSTEP,
                                 sim_plant=bool(cfg.robot_ids_on(PlantKind.SIM)), dt=cfg.run.dt,
                                 duration=cfg.run.duration)
    real = cfg.robot_ids_on(PlantKind.ROS2)
    source = "plant.kind" if cfg.plant.kind is PlantKind.ROS2 else next(
        (f"robots[{k}].plant" for k, rc in enumerate(cfg.robots) if rc.plant is PlantKind.ROS2),
        "")
    problems += ros2_problems(cfg.ros2, source=source, realtime=cfg.run.mode is Mode.REALTIME,
                              time_scale=cfg.realtime.time_scale, robot_ids=real)
    sf = cfg.safety
    problems += safety_problems(
        sf, r_d=pot.r_d, R_s=pot.R_s, axle_length=cfg.robot.axle_length,
        v_max=cfg.robot.max_speed, ids=ids, real_robots=real, require=cfg.ros2.require_safety,
        period=cfg.run.dt if cfg.run.mode is Mode.LOCKSTEP else max(
            cfg.run.dt, 1 / cfg.realtime.control_rate),
        close_starts=starts_within([r.start[:2] for r in cfg.robots], sf.radius)
        if sf is not None and sf.radius > 0 else [])
    problems += start_margins(sf, cfg.robot.axle_length, [
        (f"robots[{k}]", r.start) for k, r in enumerate(cfg.robots)], cfg.obstacles)
    problems += obstacle_problems(
        cfg.obstacles, cfg.avoidance,
        [(f"robots[{k}]", (r.start[0], r.start[1])) for k, r in enumerate(cfg.robots)]
        + [(f"leaders[{k}]", (lv.start[0], lv.start[1])) for k, lv in enumerate(cfg.leaders)],
        pot.r_d, pot.R_s)
    if not pot.c < pot.r_d:
        return problems  # the distance checks below need a valid barrier
    for a, b, d in starts_within([r.start[:2] for r in cfg.robots], pot.c):
        problems.append(
            f"robots[{a}].start, robots[{b}].start: robots {ids[a]} and {ids[b]} start "
            f"{d:g} apart, not farther than c = {pot.c:g} (infinite barrier)"
        )

    return problems


def config_warnings(cfg: Config) -> list[str]:
    """What a valid config does that the paper does not guarantee, one line each (``swarm
    check`` prints them): §6.2 keeps the formation's orientation with two leaders exactly r_d
    apart on equal paths; other leaders (two groups each behind its own, different paths) run,
    without that guarantee."""
    lines = []
    r_d = cfg.potential.r_d
    for (ka, la), (kb, lb) in itertools.combinations(enumerate(cfg.leaders), 2):
        if _path_of(la, cfg) != _path_of(lb, cfg):
            lines.append(f"leaders[{kb}]: its path differs from leaders[{ka}]'s: §6.2's "
                         "orientation guarantee needs equal velocities")
        off = math.dist(la.start[:2], lb.start[:2])
        if not math.isclose(off, r_d, rel_tol=_OFFSET_RTOL):
            lines.append(f"leaders[{ka}].start, leaders[{kb}].start: leaders {la.id} and {lb.id} "
                         f"are {off:g} apart: §6.2's orientation guarantee needs "
                         f"||r_lvij|| = r_d = {r_d:g}")
    return lines


def _path_of(lv: LeaderConfig, cfg: Config) -> tuple[Any, ...]:
    """What makes two leaders' velocities equal at every tick: their pieces (a waypoint
    plan's depend on the start), or their lemniscate and start heading."""
    if lv.steer is not None:
        return lv.steer, None
    if lv.lemniscate is not None:
        return lv.lemniscate, lv.start[2]
    m = cfg.robot
    return plan_of(lv.start, lv.u, lv.omega, lv.segments, lv.waypoints,
                   default_turn_rate(m.wheel_radius, m.max_wheel_speed, m.axle_length)), None


def _reach_problems(cfg: Config) -> list[str]:
    """Every robot and leader stays within the wire's range (±LIMIT) for the whole run, at
    its top speed: a pose the wire refuses would silently take the robot out of the run."""
    problems = []
    movers = [(f"robots[{k}]", r.start, cfg.robot.max_speed) for k, r in enumerate(cfg.robots)]
    movers += [(f"leaders[{k}]", lv.start, top_speed(lv.u, lv.segments, lv.waypoints,
                                                     lv.lemniscate, lv.steer, cfg.robot.max_speed))
               for k, lv in enumerate(cfg.leaders)]
    for where, (x, y, _), speed in movers:
        reach = max(abs(x), abs(y)) + speed * cfg.run.duration
        if reach > LIMIT:
            problems.append(
                f"{where}.start: starting at ({x:g}, {y:g}) at up to {speed:g} per s for "
                f"{cfg.run.duration:g} s, it can reach {reach:.3g}, beyond ±{LIMIT:g}, the "
                "wire's range")
    return problems
