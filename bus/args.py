"""What every role process shares at its start: its command line, its config, its Role.

``python -m agents CONFIG --connect tcp/10.0.0.5:7447 --run-id lab1 --id 3`` (or
``swarm agent ...``) parses the arguments every role takes
(:func:`bus.process.add_role_arguments`) plus the role's own, loads the
config (every problem one ``error:`` line), opens the :class:`~bus.role.Role` and runs the
role's body with it. A user mistake is one line and exit code 1, never a traceback.
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import sys
from collections.abc import Callable, Iterable, Sequence
from contextlib import ExitStack
from pathlib import Path

from swarm.config.model import Config, ConfigError, Mode, read_config
from swarm.config.overrides import Override, OverrideError, overrides_of, parse_override
from swarm.wire.keys import Member, run_id_problem

from .access import AccessError
from .priority import realtime_priority
from .process import CONFIG_HELP, RUN_ID_HELP, add_role_arguments
from .role import Role, RoleArgs
from .session import SessionError, zenoh_table_problems

__all__ = ["CONFIG_DIGEST_FILE", "CONFIG_HELP", "RUN_ID_HELP", "Member",
           "add_override_arguments", "checked_config", "config_or_report", "format_members",
           "number_above", "output_problem", "overrides_or_report", "parse_members", "role_main",
           "run_id", "tick_path_priority"]


RoleBody = Callable[[Role, argparse.Namespace], int]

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
                   overrides: Sequence[Override] = ()) -> tuple[Config, bytes] | None:
    """:func:`config_or_report` with the bytes it was read from, read once; with ``sha256``,
    a file of other bytes or other overrides is refused first (``who``, a role, names itself
    in that line)."""
    try:
        cfg, data = read_config(path, sha256, overrides)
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


def _override(text: str) -> Override:
    """An argparse type: ``PATH=VALUE`` (:func:`swarm.config.overrides.parse_override`)."""
    try:
        return parse_override(text)
    except OverrideError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def add_override_arguments(p: argparse.ArgumentParser) -> None:
    """``--set PATH=VALUE`` (repeatable), ``--seed N``, ``--duration S``: config fields set on
    the command line (``swarm check``, ``sim``, ``up``), validated as the file is."""
    p.add_argument("--set", type=_override, action="append", default=[], metavar="PATH=VALUE",
                   help="set a config field (a dotted path, a TOML value: formation.k_a=1, "
                        "robots[0].start=[0,0,0]), validated as the file is and recorded in "
                        "the log and the .npz; repeatable")
    p.add_argument("--seed", type=int, metavar="N", help="set run.seed")
    p.add_argument("--duration", type=number_above(0, float), metavar="S",
                   help="set run.duration, in simulated seconds")


def overrides_or_report(args: argparse.Namespace) -> list[Override] | None:
    """The overrides :func:`add_override_arguments` parsed, as one list; None after one
    ``error:`` line for a field set twice."""
    try:
        return overrides_of(args.set, seed=args.seed, duration=args.duration)
    except OverrideError as err:
        print(f"error: {err}", file=sys.stderr)
        return None


def number_above(low: float, kind: type[int] | type[float], *,
                 inclusive: bool = False) -> Callable[[str], float]:
    """An argparse type: a finite number (``kind``) above ``low`` (or equal, with
    ``inclusive``)."""
    def parse(text: str) -> float:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text} is not a finite number")
        if value < low or (value == low and not inclusive):
            raise argparse.ArgumentTypeError(
                f"{text} must be {'at least' if inclusive else 'above'} {low:g}")
        return value
    return parse


def run_id(text: str) -> str:
    """An argparse type: a run id (:func:`swarm.wire.keys.run_id_problem`)."""
    if (problem := run_id_problem(text)) is not None:
        raise argparse.ArgumentTypeError(problem)
    return text


def _same(a: Path, b: Path) -> bool:
    if a.exists() and b.exists():
        return os.path.samefile(a, b)
    return a.resolve() == b.resolve()


def output_problem(path: Path, inputs: dict[str, str | Path | None]) -> str | None:
    """Why a command may not write ``path`` (None if it may): it is one of its ``inputs``
    (what -> path; None: not given), or its directory does not exist (it is not made)."""
    for what, given in inputs.items():
        if given is not None and _same(path, Path(given)):
            return f"{path}: is the {what} ({given}); write the output elsewhere"
    parent = path.parent
    if not parent.is_dir():
        return f"{path}: cannot write: its directory {parent} does not exist"
    return None


def parse_members(text: str) -> list[Member]:
    """``"recorder:0,leader:0,agent:1-3"`` -> [(recorder, 0), (leader, 0), (agent, 1), ...];
    a name without ids means id 0. Raises ValueError naming the bad item."""
    out: list[Member] = []
    for item in filter(None, (s.strip() for s in text.split(","))):
        name, _, ids = item.partition(":")
        lo, _, hi = (ids or "0").partition("-")
        try:
            first, last = int(lo), int(hi or lo)
        except ValueError:
            raise ValueError(f"{item!r}: ids must be N or N-M") from None
        if not name or last < first:
            raise ValueError(f"{item!r}: expected ROLE[:N[-M]]")
        out += [(name, i) for i in range(first, last + 1)]
    return out


def format_members(members: Iterable[Member]) -> str:
    """The inverse of :func:`parse_members` (one item per member)."""
    return ",".join(f"{name}:{i}" for name, i in members)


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
    add_role_arguments(p, first_help=CONFIG_HELP, id_help=id_help, run_id_type=run_id,
                       session=True)
    p.add_argument("--config-sha256", metavar="HEX",
                   help="refuse to join unless the config's bytes (and --set) have this "
                        "SHA-256 (swarm up gives every role the one it checked)")
    p.add_argument("--set", type=_override, action="append", default=[], metavar="PATH=VALUE",
                   help="a config field set on the launcher's command line (swarm up passes "
                        "each on)")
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
    checked = checked_config(args.config, _run_digest(args), f"{name} {args.id}", args.set)
    if checked is None:
        return 1
    cfg, args.config_bytes = checked
    role_args = RoleArgs(endpoint=args.connect, run_id=args.run_id,
                         zenoh_config_file=args.zenoh_config, credentials=args.credentials,
                         certs=args.certs, router=args.router,
                         connect_timeout=args.connect_timeout,
                         parent_pid=args.parent_pid, death_signal=args.death_signal)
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
