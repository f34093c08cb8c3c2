"""``swarm up``, and ``swarm <role>`` for every role of the registry.

Each role is runnable alone, on any host that reaches the Zenoh endpoint:
``swarm agent CONFIG --id 3 --connect tcp/10.0.0.5:7447 --run-id lab1`` runs
``python -m agents`` with those arguments (:func:`bus.args.role_main` parses them).
"""

from __future__ import annotations

import argparse
import runpy
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from bus.args import config_or_report
from bus.session import SessionError

from .registry import ROLES, RoleSpec

__all__ = ["register_runtime_commands", "run_role_command"]


def run_role_command(spec: RoleSpec, argv: Sequence[str]) -> int:
    """``swarm <role> ARGS``: exactly ``python -m <module> ARGS``."""
    sys.argv = [f"swarm {spec.name}", *argv]
    try:
        runpy.run_module(spec.module, run_name="__main__", alter_sys=True)
    except SystemExit as done:
        return done.code if isinstance(done.code, int) else 1
    return 0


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


def cmd_acl(args: argparse.Namespace) -> int:
    from bus.access import AccessError, acl_json5

    from .up import OBSERVER

    cfg = config_or_report(args.config)
    if cfg is None:
        return 1
    members = [(spec.name, i) for spec in ROLES for i in spec.ids(cfg)] + [OBSERVER]
    try:
        print(acl_json5(cfg, args.run_id, members, {s.name: s.profile for s in ROLES}), end="")
    except AccessError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    return 0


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
    sp = add("acl", cmd_acl, "print the run's Zenoh access rules as a router config (zenohd -c)")
    sp.add_argument("config")
    sp.add_argument("--run-id", required=True, help="the rules hold for swarm/<run-id>/ only")

    for spec in ROLES:
        # Listed for `swarm --help`; `swarm.cli.main` hands the arguments to the module.
        add(spec.name, None, f"one {spec.name} process (python -m {spec.module}; --help there)",
            add_help=False)
