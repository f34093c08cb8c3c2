"""The ``swarm`` command line. Subcommands are plain functions returning an exit code."""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from bus.args import config_or_report
from launcher.ros2_cli import register_ros2_commands
from runlog.cli import register_log_commands
from swarm.config.argtypes import (
    CONFIG_HELP,
    add_override_arguments,
    number_above,
    output_problem,
    overrides_or_report,
)
from sweep.cli import register_sweep_command

from .registry import role_named
from .runtime_cli import run_role_command

__all__ = ["main"]

EXIT_USAGE = 2

DESCRIPTION = (
    "A robot swarm's formation control and trajectory tracking with potential functions "
    "(unicycle robots, the paper's §6): every robot is its own process over Zenoh. Validate "
    "a config (check), simulate it in one process (sim), run it as processes (up), inspect "
    "and replay its log (log, replay). `swarm COMMAND --help` for each command.")


_BIG_TRAJECTORY = 1 << 30
"""Bytes of trajectory above which ``swarm check`` warns (memory, and the .npz file)."""


def cmd_check(args: argparse.Namespace) -> int:
    """``swarm check``: the config validated, one line per problem; its size on success."""
    from swarm.analysis.obstacles import leaders_through_obstacles
    from swarm.config.model import config_warnings
    from swarm.law.controller import ControllerError, load_controller
    from swarm.sim.trajectory import trajectory_bytes

    overrides = overrides_or_report(args)
    cfg = None if overrides is None else config_or_report(args.config, overrides)
    if cfg is None or overrides is None:
        return 1
    try:
        controller = load_controller(cfg.controller)
    except ControllerError as err:
        print(f"error: {args.config}: {err}", file=sys.stderr)
        return 1
    size = trajectory_bytes(cfg)
    law = ("" if controller is None else f"; controller {controller.name}, source SHA-256 "
           f"{controller.sha256[:16]}..., params {dict(controller.params)}")
    set_ = "".join(f" --set {o.text}" for o in overrides)
    print(f"{args.config}{set_}: ok ({len(cfg.robots)} robots, {len(cfg.leaders)} virtual "
          "leaders, "
          f"{cfg.steps} ticks of {cfg.run.dt:g} s, {cfg.run.mode.value}; trajectory "
          f"{_megabytes(size)}{law})")
    for line in config_warnings(cfg) + leaders_through_obstacles(cfg):
        print(f"warning: {args.config}: {line}", file=sys.stderr)
    if size > _BIG_TRAJECTORY:
        print(f"warning: {args.config}: the run's trajectory takes {_megabytes(size)} of memory "
              "and as much in trajectory.npz", file=sys.stderr)
    return 0


def _megabytes(size: int) -> str:
    return f"{size / 1e6:,.1f} MB"


def cmd_sim(args: argparse.Namespace) -> int:
    """``swarm sim``: the whole closed loop in one process, its trajectory saved and summarised."""
    import dataclasses
    import time

    from swarm.analysis.metrics import format_summary, summarize
    from swarm.law.controller import ControllerError
    from swarm.sim.run import sim_path, simulate

    overrides = overrides_or_report(args)
    cfg = None if overrides is None else config_or_report(args.config, overrides)
    if cfg is None or overrides is None:
        return 1
    steered = [k for k, lv in enumerate(cfg.leaders) if lv.steer is not None]
    if steered:
        print(f"error: {args.config}: leaders[{steered[0]}].steer: a steered leader is driven "
              "live at run time; swarm sim cannot make its references (swarm up runs it)",
              file=sys.stderr)
        return 1
    out = Path(args.output or Path(args.config).with_suffix(".sim.npz").name)
    problem = output_problem(out, {"config": args.config})
    if problem is not None:
        print(f"error: -o {problem}", file=sys.stderr)
        return 1
    try:  # fail before the run, not after it: is the directory writable?
        tempfile.TemporaryFile(dir=out.parent).close()
    except OSError as err:
        print(f"error: -o {out}: cannot write ({err.strerror})", file=sys.stderr)
        return 1
    faults: dict[int, tuple[int, str, int]] = {}

    def fault(robot: int, tick: int, what: str) -> None:
        first, why, n = faults.get(robot, (tick, what, 0))
        faults[robot] = (first, why, n + 1)

    t0 = time.perf_counter()
    try:
        traj = simulate(cfg, progress=sys.stderr.isatty() if args.progress is None
                        else args.progress, exact=args.exact, on_fault=fault)
    except ControllerError as err:
        print(f"error: {args.config}: {err}", file=sys.stderr)
        return 1
    wall = time.perf_counter() - t0
    for robot, (first, why, n) in sorted(faults.items()):
        print(f"warning: robot {robot}: {why} at tick {first}; stopped for {n} of "
              f"{cfg.steps} ticks", file=sys.stderr)
    traj = dataclasses.replace(traj, overrides=tuple(o.text for o in overrides))
    try:
        traj.save(out)
    except OSError as err:
        print(f"error: {out}: cannot write ({err.strerror})", file=sys.stderr)
        return 1
    print(format_summary(summarize(traj)))
    rate = cfg.steps * len(cfg.robots) / wall
    path = sim_path(cfg, args.exact)
    print(f"{cfg.steps} ticks in {wall:.2f} s wall ({rate:,.0f} robot-steps/s, {path})")
    print(f"trajectories: {out} (numpy.load, or swarmlab.read; arrays in docs/python.md; "
          "theta = 0 along +y)")
    if cfg.realism.network:
        print("note: realism.loss and realism.delay_ms act on the messages between processes "
              "(swarm up); swarm sim has none, so they were not applied")
    return 0


def cmd_gen(args: argparse.Namespace) -> int:
    """``swarm gen``: a config of N robots at seeded random starts."""
    from swarm.config.generate import GenerateError, generate_config

    if args.groups > args.n:
        print(f"error: --groups {args.groups}: more groups than robots ({args.n})",
              file=sys.stderr)
        return 1
    out = Path(args.output)
    if (out.exists() or out.is_symlink()) and not args.force:
        print(f"error: -o {out}: exists already (--force replaces it)", file=sys.stderr)
        return 1
    try:
        text = generate_config(
            args.n, seed=args.seed, spacing=args.spacing, groups=args.groups, gap=args.gap,
            duration=args.duration, leader=args.leader, argv=shlex.join(sys.argv[2:]),
        )
    except GenerateError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    try:
        out.write_text(text, encoding="utf-8")
    except OSError as err:
        print(f"error: {args.output}: cannot write ({err.strerror})", file=sys.stderr)
        return 1
    print(f"wrote {args.output}")
    return 0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="swarm", description=DESCRIPTION)
    sub = p.add_subparsers(dest="command", required=True)

    def add(
        name: str, fn: Callable[[argparse.Namespace], int] | None, help: str, **kw: Any
    ) -> argparse.ArgumentParser:
        sp = sub.add_parser(name, help=help, description=help, **kw)
        sp.set_defaults(fn=fn, parser=sp)
        return sp

    sp = add("check", cmd_check, "validate a config; one line per problem")
    sp.add_argument("config", help="the TOML config to check")
    add_override_arguments(sp)

    sp = add("sim", cmd_sim, "run the whole closed loop in one process and print the summary")
    sp.add_argument("config", help=CONFIG_HELP)
    sp.add_argument("-o", "--output", metavar="FILE.npz",
                    help="trajectory file, in an existing directory (default: <config>.sim.npz "
                         "here)")
    sp.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                    help="show a progress bar (default: when stderr is a terminal)")
    sp.add_argument("--exact", action="store_true",
                    help="the per-robot reference path (swarm.law.control.control_step per robot, "
                         "what a lockstep run equals bit for bit) instead of the compiled one")
    add_override_arguments(sp)

    sp = add("gen", cmd_gen, "write a config with N robots at seeded random starts")
    sp.add_argument("n", type=number_above(1, int, inclusive=True),
                    help="number of robots")
    sp.add_argument("-o", "--output", required=True, metavar="FILE.toml",
                    help="the config file to write")
    sp.add_argument("--seed", type=number_above(0, int, inclusive=True), default=0,
                    help="seed of the random starts (and the config's run.seed; default 0)")
    sp.add_argument("--spacing", type=number_above(0, float), default=200.0, metavar="CM",
                    help="side of the square per robot, in cm: the density (default 200)")
    sp.add_argument("--groups", type=number_above(1, int, inclusive=True), default=1,
                    help="number of groups of robots, side by side (default 1)")
    sp.add_argument("--gap", type=number_above(0, float, inclusive=True), default=2000.0,
                    metavar="CM", help="distance between groups, in cm (default 2000)")
    sp.add_argument("--duration", type=number_above(0, float), default=60.0, metavar="S",
                    help="the run's length, in simulated seconds (default 60)")
    sp.add_argument("--leader", action="store_true", help="robot 1 tracks a virtual leader")
    sp.add_argument("--force", action="store_true", help="replace the -o file if it exists")

    from launcher.runtime_cli import register_runtime_commands

    register_runtime_commands(add)
    register_log_commands(add)
    register_sweep_command(add)
    register_ros2_commands(add)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """``swarm ...``: a role command (``swarm agent ...``) or a subcommand; the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    spec = role_named(argv[0]) if argv else None
    if spec is not None:
        return run_role_command(spec, argv[1:])
    args, unknown = _parser().parse_known_args(argv)
    if unknown:  # the subcommand's usage, not the top level's
        args.parser.error(f"unrecognized arguments: {' '.join(unknown)}")
    try:
        return int(args.fn(args))
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (`swarm sim ... | head`): its output is not wanted any more,
        # and Python must not complain again when it flushes stdout at exit.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())
