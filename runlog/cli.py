"""``swarm log info|recover|plot`` and ``swarm replay``: the log tools."""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

from swarm.config.argtypes import number_above, run_id

from .logfile import LogError

__all__ = ["register_log_commands"]


def _error(line: str) -> int:
    print(f"error: {line}", file=sys.stderr)
    return 1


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
    if log.finished:
        state = "finished and intact already"
    elif log.damage:
        state = (f"damaged, {len(log.damage)} part(s) dropped, {log.lost_messages:,} messages "
                 "known lost")
    else:
        state = f"unfinished ({log.truncated})"
    print(f"{args.input}: {state}; wrote {len(log.messages):,} messages "
          f"({log.readable_bytes:,} of {log.size:,} bytes readable) to {args.output}")
    for d in log.damage:
        print(f"  dropped: {d.describe()}")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from swarm.wire.codec import decode
    from swarm.wire.messages import MessageError

    from .logfile import read_log
    from .plot import plot_timing, plot_trajectory
    from .readback import config_of, trajectory_of
    from .topics import TIMING_TOPIC, CommandTiming, trajectory_topic

    try:
        log = read_log(args.log, keep=lambda t: trajectory_topic(t) or t == TIMING_TOPIC)
        log.require_undamaged()
        traj = trajectory_of(log, config_of(log))
        files = plot_trajectory(traj, args.output, unit=args.unit)
        timing = log.metadata.get("swarm.timing")
        samples = [decode(CommandTiming, m.data, m.topic) for m in log.messages
                   if m.topic == TIMING_TOPIC]
        if timing and samples:
            files.append(plot_timing(samples, float(timing["period_ms"]), args.output))
    except MessageError as err:
        return _error(f"{args.log}: {err}")
    except LogError as err:
        return _error(str(err))
    except OSError as err:
        return _error(f"{args.output}: cannot write ({err.strerror})")
    for f in files:
        print(f"wrote {f}")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from .rosbag.export import export
    from .rosbag.layout import write_bag_layout

    out = Path(args.ros2)
    if not out.parent.is_dir():
        return _error(f"{out.parent}: does not exist (the bag's directory is made in it)")
    try:
        res = export(args.log, out, metres=args.metres_per_unit, progress=sys.stderr.isatty())
    except LogError as err:
        return _error(str(err))
    if args.layout is not None:
        try:
            print(f"wrote {write_bag_layout(res.config, args.layout)} (a Foxglove Studio layout "
                  "for it: Layouts > Import)")
        except OSError as err:
            return _error(f"{args.layout}: cannot write ({err.strerror})")
    print(f"wrote {res.path}: {res.messages:,} messages on {len(res.counts)} topics in "
          f"{res.seconds:.2f} s ({res.metres_per_unit:g} m per length unit)")
    width = max(map(len, res.counts), default=0)
    for topic, n in sorted(res.counts.items()):
        print(f"  {topic:<{width}}  {n:>8,}")
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    if args.verify:
        return _verify(args.log)
    from .replay import replay

    if args.speed < 0:
        return _error("--speed must be >= 0")
    return replay(args.log, speed=args.speed, run_id=args.run_id, endpoint=args.connect,
                  wait_for=args.wait_for, wait_timeout=args.wait_timeout)


EXIT_INCOMPLETE = 3
"""``--verify`` of a log that is not finished: what it holds matched, but it is not whole."""


def _verify(path: str) -> int:
    from swarm.config.model import Mode

    from .logfile import read_log
    from .readback import config_of
    from .topics import tick_topic
    from .verify import verify_log

    try:
        log = read_log(path, keep=lambda t: tick_topic(t) or t.startswith("event/"))
        log.require_undamaged()
        cfg = config_of(log)
        res = verify_log(log, cfg)
    except LogError as err:
        return _error(str(err))
    if res.checked == 0 and not res.divergences:
        return _error(f"{path}: no WheelCommand messages to verify")
    span = f"ticks {res.first_tick} to {res.last_tick} of {cfg.steps}"
    if res.divergences:
        print(f"DIVERGENCE: first at {res.first.describe() if res.first else '?'}")
        kinds = Counter(d.kind for d in res.divergences)
        print(f"{len(res.divergences)} divergences in {span} ({res.checked} commands "
              "recomputed): " + ", ".join(f"{n} {k}" for k, n in kinds.most_common()))
        if res.controller is not None and kinds["differs"]:
            print(f"controller {res.controller} is not a pure function of its inputs: "
                  f"{kinds['differs']} of its commands recomputed from the logged inputs differ "
                  "(state kept between calls, randomness, the clock, or a call over its budget)")
        return 1
    if res.unverifiable:
        print(f"UNVERIFIABLE: {len(res.unverifiable)} commands' inputs are not all in the log "
              f"(first: {res.unverifiable[0].describe()}); the {res.checked} others of {span} "
              "match")
        return EXIT_INCOMPLETE
    if not log.finished or res.cut_from is not None:
        why = log.truncated or "the log ends before the run's end"
        cut = ("" if not res.cut else f"; {res.cut} commands of its last ticks (from tick "
               f"{res.cut_from}) are cut off, or their inputs are")
        print(f"INCOMPLETE: the log does not hold the whole run ({why}); the {res.checked} "
              f"commands of "
              f"{span} match{cut}; the rest of the run is not in it")
        return EXIT_INCOMPLETE
    if res.over_budget:
        print(f"note: {res.over_budget} commands were stops for calls over the controller's "
              "budget (wall time: not recomputable, neither judged)")
    whole = ("present once and match" if cfg.run.mode is Mode.LOCKSTEP else
             "(realtime: each from the inputs it records) match")
    refs = ("" if not res.references else f"; its {res.references} leader references equal "
            "their paths' (swarm.law.paths.references)")
    print(f"all {res.checked} commands of {span} {whole} in every field "
          "(recomputed with swarm.law.control.control_step from the logged inputs"
          f"{'' if res.controller is None else ', controller ' + res.controller}){refs}")
    return 0


def register_log_commands(add: Callable[..., Any]) -> None:
    """Adds the log subcommands to the `swarm` parser."""
    sp = add("log", None, "inspect, recover and plot MCAP logs written by `swarm recorder`")
    sub = sp.add_subparsers(dest="log_command", required=True)

    def tool(name: str, line: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=line, description=line)

    p = tool("info", "what a log holds: whether it is finished and whole, channels and counts, "
                     "duration, config, faults and their effects, realtime timing, the summary")
    p.add_argument("log", help="the MCAP log (a run's runs/<config>-<run id>/log.mcap)")
    p.add_argument("--config", action="store_true", help="print the config TOML verbatim")
    p.set_defaults(fn=cmd_info)

    p = tool("recover", "write a finished copy of a log whose writer died or that is damaged, "
                        "keeping every intact record and saying what was dropped")
    p.add_argument("input", help="the unfinished or damaged MCAP log")
    p.add_argument("output", help="the finished copy to write (not the input)")
    p.set_defaults(fn=cmd_recover)

    p = tool("plot", "PNG figures like the paper's Figs. 6-9 (and a realtime run's timing)")
    p.add_argument("log", help="the MCAP log")
    p.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="the directory the PNG files go into")
    p.add_argument("--unit", help="axis length unit (default: the config's run.length_unit)")
    p.set_defaults(fn=cmd_plot)

    p = tool("export", "write a log as a ROS 2 bag (rosbag2, MCAP storage, CDR): /tf, poses, "
                       "cmd_vel, markers, events and summary, in metres")
    p.add_argument("log", help="the MCAP log")
    p.add_argument("--ros2", required=True, metavar="DIR",
                   help="the rosbag2 directory to write (new; its parent must exist)")
    p.add_argument("--metres-per-unit", type=number_above(0, float), metavar="M",
                   help="metres per config length unit (default: [ros2] metres_per_unit of a "
                        "ROS 2 run, else run.length_unit's)")
    p.add_argument("--layout", type=Path, metavar="FILE.json",
                   help="also write a Foxglove Studio layout for the bag (a 3D panel: /tf "
                        "frames and the markers)")
    p.set_defaults(fn=cmd_export)

    sp = add("replay", cmd_replay, "republish a log's messages on Zenoh, or --verify it")
    sp.add_argument("log", help="the MCAP log")
    sp.add_argument("--speed", type=number_above(0, float, inclusive=True), default=1.0,
                    help="playback speed factor; 0 = as fast as possible")
    sp.add_argument("--run-id", type=run_id, help="run id to publish under (default: the log's)")
    sp.add_argument("--connect", metavar="ENDPOINT",
                    help="connect to this Zenoh endpoint (default: open a loopback router)")
    sp.add_argument("--wait-for", type=number_above(0, int, inclusive=True), default=0, metavar="N",
                    help="first wait for N recorders of the run id (liveliness tokens)")
    sp.add_argument("--wait-timeout", type=number_above(0, float), default=60.0, metavar="S",
                    help="how long --wait-for waits, in seconds (default 60)")
    sp.add_argument("--verify", action="store_true",
                    help="recompute every WheelCommand from the logged inputs and compare every "
                         "field (exit 0 all match, 1 a divergence, 3 the log is not whole)")
