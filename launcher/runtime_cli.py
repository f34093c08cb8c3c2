"""``swarm up`` and the role subcommands ``swarm world|agent|leader``.

Each role is runnable alone, on any host that reaches the Zenoh endpoint:
``swarm agent CONFIG --id 3 --connect tcp/10.0.0.5:7447 --run-id lab1``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bus.args import config_or_report
from bus.role import Role, RoleArgs
from bus.session import SessionError

__all__ = ["add_role_arguments", "register_runtime_commands", "role_args"]


def add_role_arguments(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("config")
    sp.add_argument("--connect", required=True, metavar="ENDPOINT",
                    help="Zenoh endpoint of the run's router, e.g. tcp/127.0.0.1:7447")
    sp.add_argument("--run-id", required=True, help="keys live under swarm/<run-id>/")
    sp.add_argument("--zenoh-config", help="a Zenoh config file applied under the [zenoh] table")
    sp.add_argument("--parent-pid", type=int, help=argparse.SUPPRESS)


def role_args(args: argparse.Namespace) -> RoleArgs:
    return RoleArgs(endpoint=args.connect, run_id=args.run_id,
                    zenoh_config_file=args.zenoh_config, parent_pid=args.parent_pid)


def _run_role(name: str, rid: int, args: argparse.Namespace,
              body: Callable[[Role], int]) -> int:
    cfg = config_or_report(args.config)
    if cfg is None:
        return 1
    if name == "agent" and rid not in cfg.robot_ids:
        print(f"error: --id: robot {rid} is not in {args.config}", file=sys.stderr)
        return 1
    try:
        role = Role.open(name, rid, cfg, role_args(args))
    except SessionError as err:
        print(f"error: {name}: {err}", file=sys.stderr)
        return 1
    with role:
        return body(role)


def cmd_world(args: argparse.Namespace) -> int:
    from simworld.world import run_world

    awaited = [r for r in args.await_roles.split(",") if r]
    return _run_role("world", 0, args,
                     lambda role: run_world(role, awaited, args.startup_timeout))


def cmd_agent(args: argparse.Namespace) -> int:
    from agents.agent import run_agent

    return _run_role("agent", args.id, args, run_agent)


def cmd_leader(args: argparse.Namespace) -> int:
    from leader.leader import run_leader

    return _run_role("leader", 0, args, run_leader)


def cmd_up(args: argparse.Namespace) -> int:
    from .up import LaunchError, UpOptions, up

    cfg = config_or_report(args.config)
    if cfg is None:
        return 1
    opts = UpOptions(config_path=Path(args.config), out_dir=args.out, run_id=args.run_id,
                     zenoh_config_file=args.zenoh_config, progress=args.progress,
                     startup_timeout=args.startup_timeout, record=not args.no_record)
    try:
        return up(cfg, opts)
    except (SessionError, LaunchError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1


def register_runtime_commands(add: Callable[..., Any]) -> None:
    sp = add("up", cmd_up, "run every role as its own OS process and print the summary")
    sp.add_argument("config")
    sp.add_argument("--out", type=Path, help="run directory (default runs/<config>-<run id>)")
    sp.add_argument("--run-id", help="default: a fresh random id")
    sp.add_argument("--zenoh-config", help="a Zenoh config file for every session")
    sp.add_argument("--startup-timeout", type=float, default=60.0,
                    help="seconds to wait for every role to be live")
    sp.add_argument("--no-record", action="store_true", help="do not start the recorder")
    sp.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                    help="show live progress (default: when stderr is a terminal)")

    sp = add("world", cmd_world, "the world role: integrates every robot (ground truth)")
    add_role_arguments(sp)
    sp.add_argument("--await", dest="await_roles", default="",
                    help="comma-separated roles (recorder,leader) to wait for before tick 0")
    sp.add_argument("--startup-timeout", type=float, default=60.0)

    sp = add("agent", cmd_agent, "the agent role of one robot")
    add_role_arguments(sp)
    sp.add_argument("--id", type=int, required=True, help="robot id")

    sp = add("leader", cmd_leader, "the leader role: publishes every virtual leader's reference")
    add_role_arguments(sp)
