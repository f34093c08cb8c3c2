"""``swarm log info|recover|plot`` and ``swarm replay``: the log tools."""

from __future__ import annotations

import argparse
import math
import sys
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

from swarm.config.argtypes import number_above, output_problem, run_id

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
    from .figures import FigureError, all_figures, timing_figure
    from .plot import load_run, write_figures

    if args.label is not None and len(args.label) != len(args.runs):
        return _error(f"--label: {len(args.label)} labels for {len(args.runs)} runs (one each)")
    try:
        runs = [load_run(r) for r in args.runs]
        trajs = [r.trajectory for r in runs]
        figures = all_figures(trajs, labels=args.label, unit=args.unit, size=args.size,
                              snapshots=args.snapshots or (), pairs=args.pairs)
        if len(runs) == 1 and runs[0].timing is not None:
            figures["timing"] = timing_figure(*runs[0].timing, size=args.size)
    except (LogError, FigureError) as err:
        return _error(str(err))
    try:
        files = write_figures(figures, args.output, fmt=args.format, dpi=args.dpi)
    except OSError as err:
        return _error(f"{args.output}: cannot write ({err.strerror})")
    for f in files:
        print(f"wrote {f}")
    return 0


def cmd_animate(args: argparse.Namespace) -> int:
    from .animation import animate
    from .figures import FigureError
    from .plot import load_run

    out = Path(args.output)
    if (problem := output_problem(out, {"run": args.run})) is not None:
        return _error(f"-o {problem}")
    try:
        traj = load_run(args.run).trajectory
        path = animate(traj, out, speed=args.speed, fps=args.fps, unit=args.unit,
                       progress=sys.stderr.isatty() if args.progress is None else args.progress)
    except (LogError, FigureError) as err:
        return _error(str(err))
    except OSError as err:
        return _error(f"-o {out}: cannot write ({err.strerror})")
    print(f"wrote {path}")
    return 0


def _times(text: str) -> list[float]:
    """``--snapshots 0,10,30``: times in s."""
    try:
        times = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: times in s, like 0,10,30") from None
    if not times or not all(math.isfinite(t) for t in times):
        raise argparse.ArgumentTypeError(f"{text!r}: times in s, like 0,10,30")
    return times


def add_plot_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``swarm plot`` and ``swarm log plot`` (one command, two names)."""
    from .figures import SIZES
    from .plot import FORMATS

    p.add_argument("runs", nargs="+", metavar="RUN",
                   help="a log (MCAP), a trajectory (.npz of swarm sim or swarm up) or a run "
                        "directory; several are overlaid (the first solid, the next dashed)")
    p.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="the directory the figures go into (made if missing)")
    p.add_argument("--unit", help="draw lengths in this unit, converting the values (m, cm, mm, "
                                  "...; default: the config's run.length_unit)")
    p.add_argument("--format", choices=FORMATS, default="png", help="file format (default png)")
    p.add_argument("--size", choices=list(SIZES), default="screen",
                   help="figure size and font: screen (8 x 4.5 in), page (7 in wide, a "
                        "paper's text width), column (3.5 in, one column of two); default "
                        "screen")
    p.add_argument("--dpi", type=number_above(0, float), default=200.0,
                   help="resolution of a PNG (default 200)")
    p.add_argument("--snapshots", type=_times, metavar="T,T,...",
                   help="draw the formation at these times (s) on the trajectory plot: robots "
                        "as triangles along their heading, bonded links, leaders")
    p.add_argument("--pairs", choices=("bonded", "all"), default="bonded",
                   help="the distance plot's pairs: those bonded at the end (closer than 1.5 "
                        "r_d; default) or all")
    p.add_argument("--label", action="append", metavar="NAME",
                   help="a run's name in the legend, once per RUN (default run 1, run 2, ...)")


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


PLOT_HELP = ("figures like the paper's Figs. 6-9 of a log, a trajectory .npz or a run "
             "directory (and a realtime log's timing); several runs overlaid")


def register_log_commands(add: Callable[..., Any]) -> None:
    """Adds the log subcommands to the `swarm` parser."""
    sp = add("log", None, "inspect, recover and plot MCAP logs written by `swarm recorder`")
    sub = sp.add_subparsers(dest="log_command", required=True)

    def tool(name: str, line: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=line, description=line)
        p.set_defaults(parser=p)  # its usage for a wrong option
        return p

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

    p = tool("plot", PLOT_HELP)
    add_plot_arguments(p)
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

    add_plot_arguments(add("plot", cmd_plot, PLOT_HELP))

    sp = add("animate", cmd_animate, "a run as a video (.mp4) or an animated .gif: robots, "
             "their R_s links as they switch, the band, leaders and their paths, a clock")
    sp.add_argument("run", metavar="RUN", help="a log (MCAP), a trajectory .npz or a run "
                                               "directory")
    sp.add_argument("-o", "--output", required=True, metavar="FILE.mp4|FILE.gif",
                    help="the video to write (its directory must exist)")
    sp.add_argument("--speed", type=number_above(0, float), default=1.0, metavar="X",
                    help="sim seconds per video second (default 1: real time; 10: ten times "
                         "faster)")
    sp.add_argument("--fps", type=number_above(0, float), default=25.0,
                    help="frames per second (default 25)")
    sp.add_argument("--unit", help="draw lengths in this unit, converting the values")
    sp.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                    help="show a progress bar (default: when stderr is a terminal)")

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
