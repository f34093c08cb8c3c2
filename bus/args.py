"""What every role process shares at its start: its command line, its config, its Role.

``python -m agents CONFIG --connect tcp/10.0.0.5:7447 --run-id lab1 --id 3`` (or
``swarm agent ...``) parses the arguments every role takes
(:class:`bus.cmdline.RoleArgs`) plus the role's own, loads the
config (every problem one ``error:`` line), opens the :class:`~bus.role.Role` and runs the
role's body with it. A user mistake is one line and exit code 1, never a traceback.
"""

from __future__ import annotations

import argparse
import gc
import sys
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from pathlib import Path

from swarm.config.argtypes import CONFIG_HELP, output_problem, run_id
from swarm.config.model import Config, ConfigError, Mode, read_config
from swarm.config.overrides import Override, OverrideError, parse_override

from .access import AccessError
from .cmdline import RoleArgs
from .priority import realtime_priority
from .role import Role
from .session import SessionError, zenoh_table_problems

__all__ = ["CONFIG_DIGEST_FILE", "RoleBody", "checked_config", "config_or_report", "role_main",
           "tick_path_priority"]


RoleBody = Callable[[Role, argparse.Namespace], int]
"""A role's body: its opened :class:`~bus.role.Role` and its parsed arguments -> exit code."""

_OUTPUTS = ("output", "trajectory")
"""The arguments naming a file a role writes (the recorder's log, a trajectory): checked
against its inputs before anything opens."""


CONFIG_DIGEST_FILE = "config.sha256"
"""Beside a run's credentials or certificates (``swarm secrets``, ``swarm certs``): the
SHA-256 of the config they were made for, which every role of the run must have."""


def config_or_report(path: str, overrides: Sequence[Override] = ()) -> Config | None:
    """The validated config (with ``overrides`` set), or None after printing each problem as
    one `error:` line; its ``[zenoh]`` table too, as Zenoh reads it (the core does not import
    Zenoh)."""
    checked = checked_config(path, overrides=overrides)
    return None if checked is None else checked[0]


def checked_config(path: str, sha256: str | None = None, who: str = "",
                   base: str | None = None,
                   overrides: Sequence[Override] = ()) -> tuple[Config, bytes] | None:
    """:func:`config_or_report` with the bytes it was read from, read once; with ``sha256``,
    a file of other bytes or other overrides is refused first (``who``, a role, names itself
    in that line); ``base``: the directory a ``[controller]`` file is relative to, if not the
    file's."""
    try:
        cfg, data = read_config(path, sha256, None if base is None else Path(base), overrides)
    except ConfigError as err:
        for line in err.problems:
            print(f"error: {who}{': ' if who else ''}{line}", file=sys.stderr)
        return None
    problems = zenoh_table_problems(cfg.zenoh)
    for line in problems:
        print(f"error: {path}: {line}", file=sys.stderr)
    return None if problems else (cfg, data)


def _run_digest(args: argparse.Namespace) -> str | None:
    """The config SHA-256 a role must have: its launcher's (``--config-sha256``), else the
    one recorded beside its credentials or certificates (a run across hosts), else None."""
    if args.config_sha256:
        return str(args.config_sha256)
    dirs = [Path(args.credentials).parent] if args.credentials else []
    dirs += [Path(args.certs)] if args.certs else []
    for d in dirs:
        try:
            return (d / CONFIG_DIGEST_FILE).read_text(encoding="ascii").split()[0]
        except (OSError, UnicodeDecodeError, IndexError):
            continue
    return None


def tick_path_priority(cfg: Config, who: str) -> None:
    """In a realtime run, ``SCHED_FIFO`` at ``[realtime] priority`` for a process on the tick
    path (a world, an agent, the leader, a standalone router: :mod:`bus.priority`), ``who``
    naming it in the one line printed to stderr should the OS refuse."""
    if cfg.run.mode is Mode.REALTIME:
        note = realtime_priority(cfg.realtime.priority)
        if note is not None:
            print(f"note: {who}: {note}", file=sys.stderr, flush=True)


def _parser(name: str, description: str, id_help: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=f"swarm {name}", description=description)
    RoleArgs.add_arguments(p, first_help=CONFIG_HELP, id_help=id_help, run_id_type=run_id,
                           session=True)
    return p


def role_main(
    name: str,
    body: RoleBody,
    argv: Sequence[str] | None,
    *,
    description: str = "",
    id_help: str = "this instance's id (0: a run has one)",
    add_arguments: Callable[[argparse.ArgumentParser], None] | None = None,
    prepare: Callable[[Config, argparse.Namespace, ExitStack], str | None] | None = None,
    tick_path: bool = False,
) -> int:
    """Parse, load the config, ``prepare``, open the Role, run ``body``; the exit code.

    ``prepare(cfg, args, stack)`` runs before any session opens: it checks the arguments
    and may open what the role writes (kept on ``args``, its cleanup pushed on ``stack``,
    which unwinds when the role ends or cannot start); it returns a one-line problem or None.
    A ``tick_path`` role (the world, an agent, the leader) of a realtime run takes
    ``[realtime] priority`` before its session opens, so Zenoh's threads have it too.
    """
    parser = _parser(name, description, id_help)
    if add_arguments is not None:
        add_arguments(parser)
    args = parser.parse_args(argv)
    inputs = {"config": args.config, "--zenoh-config": args.zenoh_config,
              "--credentials": args.credentials, "--router": args.router}
    for dest in _OUTPUTS:
        path = getattr(args, dest, None)
        if path is not None and (problem := output_problem(Path(path), inputs)) is not None:
            print(f"error: --{dest} {problem}", file=sys.stderr)
            return 1
    try:  # as typed objects from here on (the recorder and the world record their texts)
        args.set = overrides = [parse_override(text) for text in args.set]
    except OverrideError as err:
        print(f"error: {name} {args.id}: --set {err}", file=sys.stderr)
        return 1
    checked = checked_config(args.config, _run_digest(args), f"{name} {args.id}",
                             args.controller_dir, overrides)
    if checked is None:
        return 1
    cfg, args.config_bytes = checked
    role_args = RoleArgs.of(args)
    if tick_path:
        tick_path_priority(cfg, f"{name} {args.id}")
    with ExitStack() as stack:
        problem = None if prepare is None else prepare(cfg, args, stack)
        if problem is not None:
            print(f"error: {problem}", file=sys.stderr)
            return 1
        try:
            role = stack.enter_context(Role.open(name, args.id, cfg, role_args))
        except AccessError as err:
            print(f"error: {name}: {err}", file=sys.stderr)
            return 1
        except SessionError as err:
            print(f"error: {name}: {err}", file=sys.stderr)
            return 1
        # What start-up built (modules, the config, Zenoh's objects) lives as long as the
        # process: out of the collector's sight, a full collection mid-run no longer walks
        # it (measured: the recorder's one in-run gen2 collection took 0.3 s on a busy machine)
        gc.collect()
        gc.freeze()
        return body(role, args)
