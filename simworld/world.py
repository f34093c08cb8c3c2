"""The world role: the tick protocol (:mod:`simworld.tick`) around the config's plant: the
simulated robots (:class:`simworld.plants.sim.SimPlant`), ROS 2 robots
(:class:`simworld.plants.ros2.Ros2Plant`), or both (:class:`simworld.plants.mixed.MixedPlant`:
virtual robots beside real ones)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from bus.args import role_main
from bus.process import RECORDER_FINISH
from bus.role import Role
from bus.session import SessionError
from swarm.config.argtypes import parse_members
from swarm.config.model import Mode
from swarm.config.ros2 import PlantKind
from swarm.sim.trajectory import NoStates, TrajectoryBuilder

from .plants.base import Plant
from .plants.mixed import MixedPlant
from .plants.ros2 import Ros2Plant
from .plants.sim import SimPlant
from .tick import TickServer

__all__ = ["add_clock_arguments", "main", "run_clock", "run_world"]

"""Seconds a clock waits at the end for the run's recorders to finish their logs."""


def add_clock_arguments(p: argparse.ArgumentParser) -> None:
    """What the role that drives the run (the world, or a bridge standing in for it) takes."""
    p.add_argument("--await", dest="await_members", type=parse_members, default=[],
                   metavar="ROLE:IDS,...",
                   help="other members to wait for before tick 0, e.g. recorder:0,leader:0")
    p.add_argument("--startup-timeout", type=float, default=60.0, metavar="S",
                   help="seconds to wait for every member before tick 0 (default 60)")
    p.add_argument("--trajectory", type=Path, metavar="PATH.npz",
                   help="keep the run (the states published, the commands taken, the "
                        "leaders' references heard) and save its trajectory here at the end: "
                        "for a run nothing records")


def run_clock(role: Role, args: argparse.Namespace, plant: Plant) -> int:
    """Wait for every member, then run the plant under the tick protocol to the end."""
    awaited = {role.keys.alive(name, i) for name, i in args.await_members}
    record = None if args.trajectory is None else TrajectoryBuilder()
    truth = (plant.truth if isinstance(plant, SimPlant | MixedPlant) and role.cfg.realism.plant
             else None)
    server = TickServer(role, plant, awaited, record, truth)
    role.announce()
    if not server.wait_for_members(args.startup_timeout):
        if role.stopping.is_set():
            return 0
        print(f"error: {role.name}: not every role was live within {args.startup_timeout:g} s")
        return 1
    if role.cfg.run.mode is Mode.LOCKSTEP:
        server.run_lockstep()
    else:
        server.run_realtime()
    _await_recorders(role, {i for name, i in args.await_members if name == "recorder"})
    return 0 if record is None else _save(record, role, args.trajectory,
                                          [o.text for o in args.set])


def _await_recorders(role: Role, ids: set[int]) -> None:
    """After the final clock, until the run's recorders have finished their logs (their
    tokens gone; at most ``bus.process.RECORDER_FINISH`` s): on one host this session is the run's
    router, and closing it would cut a recorder off while the run's last messages are still
    on their way to it, every member seemingly leaving the run in its log."""
    if not ids or role.stopping.is_set():
        return
    tokens = {role.keys.alive("recorder", i) for i in ids}
    role.link.await_tokens(role.keys.alive_all("recorder"), lambda alive: not alive & tokens,
                           RECORDER_FINISH, role.stopping.is_set)


def _save(record: TrajectoryBuilder, role: Role, path: Path, overrides: list[str]) -> int:
    try:
        record.build(role.cfg, overrides).save(path)
    except NoStates:
        return 0  # stopped before tick 0: nothing to save
    except OSError as err:
        print(f"error: {role.name}: {path}: cannot write ({err.strerror})", file=sys.stderr)
        return 1
    print(f"{role.name}: the run's trajectory in {path}", flush=True)
    return 0


def run_world(role: Role, args: argparse.Namespace) -> int:
    """The config's plant under the tick protocol: the simulated robots, ROS 2 robots, or
    both (every ROS 2 robot ready in its graph before the run may start; a run that did not
    drive every one of them to its end fails)."""
    real = role.cfg.robot_ids_on(PlantKind.ROS2)
    if not real:
        return run_clock(role, args, SimPlant(role.cfg))
    try:
        plant = Ros2Plant.open(role)
    except SessionError as err:
        print(f"error: {role.name}: the robots' router: {err}", file=sys.stderr)
        return 1
    with plant:
        problems = plant.preflight(role.cfg.ros2.pose_timeout, role.stopping.is_set)
        if role.stopping.is_set():
            return 0
        for line in problems:  # one per robot not ready: nothing has moved
            print(f"error: {role.name}: {line}", file=sys.stderr)
        if problems:
            return 1
        try:
            plant.start()
        except SessionError as err:
            print(f"error: {role.name}: the robots' router: {err}", file=sys.stderr)
            return 1
        both = len(real) < len(role.cfg.robots)
        code = run_clock(role, args, MixedPlant(role.cfg, plant) if both else plant)
        if plant.halted is not None:
            print(f"error: {role.name}: the run stopped: {plant.halted}", file=sys.stderr)
            return 1
        undriven = [] if role.stopping.is_set() else plant.undriven()
        for line in undriven:
            print(f"error: {role.name}: {line}", file=sys.stderr)
        return 1 if undriven else code


def main(argv: Sequence[str] | None = None) -> int:
    return role_main("world", run_world, argv, add_arguments=add_clock_arguments,
                     description="the world role: integrates every robot (ground truth)",
                     tick_path=True)
