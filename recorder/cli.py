"""``swarm recorder``, ``swarm log info|recover|plot``, ``swarm replay``."""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Callable
from typing import Any

from bus.args import config_or_report

from .logfile import LogError

__all__ = ["register_log_commands"]


def _error(line: str) -> int:
    print(f"error: {line}", file=sys.stderr)
    return 1


def cmd_recorder(args: argparse.Namespace) -> int:
    from .process import record

    cfg = config_or_report(args.config)
    if cfg is None:
        return 1
    if args.parent_pid is not None:
        from bus.role import die_with_parent

        # SIGTERM when the launcher dies: the recorder still finishes its file.
        die_with_parent(args.parent_pid, signal.SIGTERM)
    return record(cfg, args.config, endpoint=args.connect, run_id=args.run_id,
                  output=args.output, role_id=args.id, zenoh_config_file=args.zenoh_config)


def cmd_info(args: argparse.Namespace) -> int:
    from .loginfo import describe

    try:
        print(describe(args.log, show_config=args.config))
    except LogError as err:
        return _error(str(err))
    return 0


def cmd_recover(args: argparse.Namespace) -> int:
    from .loginfo import recover

    try:
        log = recover(args.input, args.output)
    except LogError as err:
        return _error(str(err))
    state = "finished already" if log.finished else f"unfinished ({log.truncated})"
    print(f"{args.input}: {state}; wrote {len(log.messages):,} messages "
          f"({log.readable_bytes:,} of {log.size:,} bytes readable) to {args.output}")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from .analysis import config_of, trajectory_of
    from .logfile import read_log
    from .loginfo import trajectory_topic
    from .plot import plot_trajectory

    try:
        log = read_log(args.log, keep=trajectory_topic)
        traj = trajectory_of(log, config_of(log))
        files = plot_trajectory(traj, args.output, unit=args.unit)
    except LogError as err:
        return _error(str(err))
    except OSError as err:
        return _error(f"{args.output}: cannot write ({err.strerror})")
    for f in files:
        print(f"wrote {f}")
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    if args.verify:
        return _verify(args.log)
    from .replay import replay

    if args.speed < 0:
        return _error("--speed must be >= 0")
    return replay(args.log, speed=args.speed, run_id=args.run_id, endpoint=args.connect,
                  wait_for=args.wait_for, wait_timeout=args.wait_timeout)


def _verify(path: str) -> int:
    from swarm.config import Mode

    from .analysis import config_of, is_wire
    from .logfile import read_log
    from .verify import verify_log

    try:
        log = read_log(path, keep=lambda t: is_wire(t) and not t.startswith(("status/",
                                                                               "event/")))
        cfg = config_of(log)
    except LogError as err:
        return _error(str(err))
    if cfg.run.mode != Mode.LOCKSTEP:
        return _error(f"{path}: a {cfg.run.mode.value} log; --verify needs a lockstep log, "
                      "where each command comes from one tick's inputs")
    res = verify_log(log, cfg)
    if res.checked == 0:
        return _error(f"{path}: no WheelCommand messages to verify")
    if res.first is not None:
        print(f"DIVERGENCE: first at {res.first.describe()}")
        print(f"{res.divergences} of {res.checked} commands differ")
        return 1
    print(f"all {res.checked} commands match (recomputed with swarm.control.robot_command "
          "+ wheel_command from the logged inputs)")
    return 0


def register_log_commands(add: Callable[..., Any]) -> None:
    """Adds the log subcommands to the `swarm` parser."""
    sp = add("recorder", cmd_recorder, "record a run's whole key space into one MCAP file")
    sp.add_argument("config")
    sp.add_argument("--connect", required=True, metavar="ENDPOINT",
                    help="Zenoh endpoint to connect to as a client, e.g. tcp/127.0.0.1:7447")
    sp.add_argument("--run-id", required=True)
    sp.add_argument("-o", "--output", required=True, metavar="PATH.mcap")
    sp.add_argument("--id", type=int, default=0, help="recorder id (liveliness token)")
    sp.add_argument("--zenoh-config", help="a Zenoh config file applied under the [zenoh] table")
    sp.add_argument("--parent-pid", type=int, help=argparse.SUPPRESS)

    sp = add("log", None, "inspect, recover and plot MCAP logs written by `swarm recorder`")
    sub = sp.add_subparsers(dest="log_command", required=True)

    p = sub.add_parser("info", help="channels, counts, duration, config, summary metrics")
    p.add_argument("log")
    p.add_argument("--config", action="store_true", help="print the config TOML verbatim")
    p.set_defaults(fn=cmd_info)

    p = sub.add_parser("recover", help="write a finished copy of a log whose writer died")
    p.add_argument("input")
    p.add_argument("output")
    p.set_defaults(fn=cmd_recover)

    p = sub.add_parser("plot", help="PNG figures like the paper's Figs. 6-9")
    p.add_argument("log")
    p.add_argument("-o", "--output", required=True, metavar="DIR")
    p.add_argument("--unit", help="axis length unit (default: the config's run.length_unit)")
    p.set_defaults(fn=cmd_plot)

    sp = add("replay", cmd_replay, "republish a log's messages on Zenoh, or --verify it")
    sp.add_argument("log")
    sp.add_argument("--speed", type=float, default=1.0,
                    help="playback speed factor; 0 = as fast as possible")
    sp.add_argument("--run-id", help="run id to publish under (default: the log's)")
    sp.add_argument("--connect", metavar="ENDPOINT",
                    help="connect to this Zenoh endpoint (default: open a loopback router)")
    sp.add_argument("--wait-for", type=int, default=0, metavar="N",
                    help="first wait for N recorders of the run id (liveliness tokens)")
    sp.add_argument("--wait-timeout", type=float, default=60.0, metavar="S")
    sp.add_argument("--verify", action="store_true",
                    help="recompute every WheelCommand from the logged inputs and compare")
