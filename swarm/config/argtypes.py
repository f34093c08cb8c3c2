"""The command lines' argument types and checks: what a user types, one line per problem.

Shared by every command (``swarm``'s, the role processes', the log tools', ``swarm sweep``'s)
and free of Zenoh, so the offline tools can take them without loading the seam. argparse
turns an ``ArgumentTypeError`` into one ``error:`` line and exit code 2.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

from swarm.config.overrides import Override, OverrideError, overrides_of, parse_override
from swarm.wire.keys import Member, run_id_problem

__all__ = ["CONFIG_HELP", "add_override_arguments", "format_members", "number_above",
           "output_problem", "overrides_or_report", "parse_members", "run_id"]

CONFIG_HELP = "the run's TOML config (swarm check validates it)"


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
