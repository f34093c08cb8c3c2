"""``swarm up``, and ``swarm <role>`` for every role of the registry.

Each role is runnable alone, on any host that reaches the Zenoh endpoint:
``swarm agent CONFIG --id 3 --connect tcp/10.0.0.5:7447 --run-id lab1`` runs
``python -m agents`` with those arguments (:func:`bus.args.role_main` parses them).
"""

from __future__ import annotations

import argparse
import runpy
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bus.access import AccessError
from bus.args import CONFIG_DIGEST_FILE, checked_config, config_or_report, tick_path_priority
from bus.cmdline import RUN_ID_HELP
from bus.session import SessionError, zenoh_config
from swarm.config.argtypes import (
    CONFIG_HELP,
    add_override_arguments,
    number_above,
    output_problem,
    overrides_or_report,
    parse_members,
    run_id,
)
from swarm.config.model import config_digest
from swarm.config.overrides import Override
from swarm.wire.keys import new_run_id

from .registry import ROLES, RoleSpec
from .rundir import LOCK_NAME, RunDir, RunDirHeld
from .secrets import Plan

if TYPE_CHECKING:
    from swarm.config.model import Config

__all__ = ["register_runtime_commands", "run_role_command"]


def run_role_command(spec: RoleSpec, argv: Sequence[str]) -> int:
    """``swarm <role> ARGS``: exactly ``python -m <module> ARGS``."""
    sys.argv = [f"swarm {spec.name}", *argv]
    try:
        runpy.run_module(spec.module, run_name="__main__", alter_sys=True)
    except SystemExit as done:
        return done.code if isinstance(done.code, int) else 1
    return 0


def _port(text: str) -> int:
    """An argparse type: a TCP port (0: any free one)."""
    port = int(number_above(0, int, inclusive=True)(text))
    if port > 65535:
        raise argparse.ArgumentTypeError(f"{text} is not a TCP port (0 to 65535)")
    return port


def cmd_up(args: argparse.Namespace) -> int:
    """``swarm up``: the config checked, then the run (:func:`launcher.up.up`)."""
    from swarm.law.controller import ControllerError, load_controller

    from .up import LaunchError, UpOptions, up

    overrides = overrides_or_report(args)
    checked = None if overrides is None else _run_config(args, overrides=overrides)
    if checked is None or overrides is None:
        return 1
    cfg, config_bytes = checked
    try:  # as every agent will, before any starts
        load_controller(cfg.controller)
    except ControllerError as err:
        print(f"error: {args.config}: {err}", file=sys.stderr)
        return 1
    if args.insecure and (args.connect or args.secrets or args.certs):
        print("error: --insecure: only for a run on this launcher's own router", file=sys.stderr)
        return 1
    if args.roles is not None and not args.connect:
        print("error: --roles: only with --connect (the run's other members join its router "
              "from other hosts)", file=sys.stderr)
        return 1
    if args.zenoh_config is not None:  # read as every role will, before any starts
        try:
            zenoh_config(mode="client", endpoint="tcp/127.0.0.1:7447",
                         config_file=args.zenoh_config)
        except SessionError as err:
            print(f"error: --zenoh-config {args.zenoh_config}: {err}", file=sys.stderr)
            return 1
    if args.connect and not (args.run_id and (args.secrets or args.certs)):
        print("error: --connect: a run on another host's router needs its --run-id and "
              "--secrets or --certs", file=sys.stderr)
        return 1
    rid = args.run_id or new_run_id()
    out = args.out or Path("runs") / f"{Path(args.config).stem}-{rid}"
    run_dir = RunDir(out)
    problem = _run_dir_problem(out, args, run_dir)
    if problem is not None:
        print(f"error: --out {problem}", file=sys.stderr)
        return 1
    opts = UpOptions(config_path=Path(args.config), config_bytes=config_bytes, out_dir=out,
                     run_id=rid,
                     zenoh_config_file=args.zenoh_config, progress=args.progress,
                     startup_timeout=args.startup_timeout, record=not args.no_record,
                     roles=args.roles, connect=args.connect, secrets_dir=args.secrets,
                     certs_dir=args.certs, live=args.live, insecure=args.insecure,
                     overrides=tuple(overrides))
    try:
        return up(cfg, opts, run_dir=run_dir)
    except (SessionError, LaunchError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1


def _run_config(args: argparse.Namespace, who: str = "",
                overrides: Sequence[Override] = ()) -> tuple[Config, bytes] | None:
    """The validated config (``overrides`` set) and its file's bytes, read once, if they are
    the run's (:func:`_run_files_problem`); else None, the reason printed in one line."""
    checked = checked_config(args.config, overrides=overrides)
    if checked is not None and (
            problem := _run_files_problem(*checked, args, overrides)) is not None:
        print(f"error: {who}{args.config}: {problem}", file=sys.stderr)
        return None
    return checked


def _run_files_problem(cfg: Config, config_bytes: bytes, args: argparse.Namespace,
                       overrides: Sequence[Override] = ()) -> str | None:
    """Why this config is not the run's (None if it is): ``swarm secrets`` and ``swarm certs``
    record the SHA-256 of the config they were made for (:func:`config_digest`: with the
    overrides and its controller's source), and every host runs that one."""
    digest = config_digest(cfg, config_bytes, overrides)
    for d in (args.secrets, args.certs):
        recorded = None if d is None else Path(d) / CONFIG_DIGEST_FILE
        if recorded is None or not recorded.is_file():
            continue
        want = recorded.read_text(encoding="ascii", errors="replace").split()
        if want[:1] != [digest]:
            return (f"not the config the run's files were made for (SHA-256 {digest[:16]}..., "
                    f"{recorded} says {(want or ['nothing'])[0][:16]}...): every host of a run "
                    "runs the same config")
    return None


def _run_dir_problem(out: Path, args: argparse.Namespace, run_dir: RunDir) -> str | None:
    """Why ``swarm up`` may not write its run into ``out`` (None if it may): a directory a
    running run holds is never touched (:mod:`launcher.rundir`: its lock is taken here, so it
    stays this run's); an existing run is replaced only with ``--overwrite``, and never when
    the directory holds an input (the run's files in it are replaced, its secrets removed);
    an explicit ``--out``'s parent must exist (only the default ``runs/`` is made)."""
    inputs = {"config": args.config, "--zenoh-config": args.zenoh_config,
              "--secrets": args.secrets, "--certs": args.certs}
    if args.out is not None and (problem := output_problem(out, inputs)) is not None:
        return problem
    if out.exists() and not out.is_dir():
        return f"{out}: exists and is not a directory"
    try:
        run_dir.take_existing()
    except RunDirHeld as running:
        return f"{out}: in use by {running}; wait for it to end or give another --out"
    except OSError as err:
        return f"{out}: cannot lock its {LOCK_NAME} ({err.strerror})"
    if out.is_dir() and any(p.name != LOCK_NAME for p in out.iterdir()):
        if not args.overwrite:
            return f"{out}: exists (a previous run?); --overwrite replaces its run"
        held = [str(p) for p in inputs.values()
                if p is not None and Path(p).resolve().is_relative_to(out.resolve())]
        if held:
            return f"{out}: holds an input ({', '.join(held)}); give another --out"
    return None


def cmd_acl(args: argparse.Namespace) -> int:
    """``swarm acl``: the run's access rules, as a standalone zenohd takes them."""
    from bus.access import acl_json5

    from .secrets import members, plan_of, profiles

    cfg = config_or_report(args.config)
    if cfg is None:
        return 1
    plan = plan_of(cfg, ROLES, live=True)
    try:
        print(acl_json5(cfg, args.run_id, members(plan), profiles(plan)), end="")
    except AccessError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    return 0


def _make_run_files(args: argparse.Namespace, what: str,
                    write: Callable[[Plan, Path], str]) -> int:
    """``swarm secrets`` / ``swarm certs``: the run's files for every member, made once."""
    from .secrets import plan_of, router_overrides

    overrides = overrides_or_report(args)
    checked = None if overrides is None else checked_config(args.config, overrides=overrides)
    if checked is None or overrides is None:
        return 1
    cfg, config_bytes = checked
    if (problem := output_problem(args.output, {"config": args.config})) is not None:
        print(f"error: -o {problem}", file=sys.stderr)
        return 1
    plan = plan_of(cfg, ROLES, live=True)
    try:
        router_overrides(cfg, args.run_id, plan)  # the rules can be made for this run id
        done = write(plan, args.output)
        (args.output / CONFIG_DIGEST_FILE).write_text(  # the config every role must have
            f"{config_digest(cfg, config_bytes, overrides)}  {args.config}"
            + "".join(f" --set {o.text}" for o in overrides) + "\n", encoding="utf-8")
    except AccessError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    except FileExistsError:
        print(f"error: {args.output}: exists ({what} are made once per run)", file=sys.stderr)
        return 1
    except OSError as err:
        print(f"error: {args.output}: cannot write ({err.strerror})", file=sys.stderr)
        return 1
    print(done)
    return 0


def cmd_secrets(args: argparse.Namespace) -> int:
    """``swarm secrets``: a run's credentials, for runs across hosts."""
    from .secrets import members, write_secrets

    def write(plan: Plan, out: Path) -> str:
        write_secrets(plan, out)
        return (f"wrote {len(members(plan))} credential files and the router's dictionary to "
                f"{out} (mode 0600): give each host the files of the roles it runs")

    return _make_run_files(args, "secrets", write)


def cmd_certs(args: argparse.Namespace) -> int:
    """``swarm certs``: a run's CA and per-member certificates (mutual TLS)."""
    from .certs import write_certs
    from .secrets import members

    def write(plan: Plan, out: Path) -> str:
        write_certs(members(plan), args.host or ["127.0.0.1", "localhost"], out, args.run_id)
        return (f"wrote the run's CA and {len(members(plan)) + 1} certificates to {out} (keys "
                "0600): give each host ca.pem and the .pem/.key of the roles it runs")

    return _make_run_files(args, "certificates", write)


def cmd_router(args: argparse.Namespace) -> int:
    """``swarm router``: a standalone router for a run across hosts, only its members let in."""
    from bus.link import Link

    from .secrets import plan_of, router_overrides

    sets = overrides_or_report(args)
    checked = None if sets is None else _run_config(args, "router: ", sets)
    if checked is None:
        return 1
    cfg = checked[0]
    tick_path_priority(cfg, "router")  # it routes every state and command of the run
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        overrides = router_overrides(cfg, args.run_id, plan_of(cfg, ROLES, live=True),
                                     secrets=args.secrets, certs=args.certs)
        with Link.open(mode="router", endpoint=args.listen, overrides=overrides | cfg.zenoh,
                       config_file=args.zenoh_config):
            print(f"router: run {args.run_id} on {args.listen}; only its members may join",
                  flush=True)
            stop.wait()
    except (AccessError, SessionError) as err:
        print(f"error: router: {err}", file=sys.stderr)
        return 1
    return 0


def _run_files_arguments(sp: argparse.ArgumentParser) -> None:
    """What ``swarm secrets`` and ``swarm certs`` take."""
    sp.add_argument("config", help=CONFIG_HELP)
    sp.add_argument("--run-id", required=True, type=run_id, help=RUN_ID_HELP)
    sp.add_argument("-o", "--output", type=Path, required=True, metavar="DIR",
                    help="the directory to make (it must not exist yet)")
    add_override_arguments(sp)  # the run's config is the file with these set


def register_runtime_commands(add: Callable[..., Any]) -> None:
    """Add ``up``, ``acl``, ``secrets``, ``certs`` and ``router`` through ``add``."""
    sp = add("up", cmd_up, "run every role as its own OS process and print the summary")
    sp.add_argument("config", help=CONFIG_HELP)
    add_override_arguments(sp)
    sp.add_argument("--out", type=Path, metavar="DIR",
                    help="the run's directory, new or empty, in an existing directory "
                         "(default runs/<config>-<run id>)")
    sp.add_argument("--run-id", type=run_id,
                    help=f"{RUN_ID_HELP} (default: a fresh random one)")
    sp.add_argument("--overwrite", action="store_true",
                    help="replace the run in an existing --out directory (its log, trajectory "
                         "and role logs)")
    sp.add_argument("--zenoh-config", metavar="FILE",
                    help="a Zenoh config file (json5) for every session")
    sp.add_argument("--startup-timeout", type=number_above(0, float), default=60.0,
                    metavar="S", help="seconds to wait for every role to be live "
                                      "(default 60)")
    sp.add_argument("--no-record", action="store_true", help="do not start the recorder")
    sp.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                    help="show live progress (default: when stderr is a terminal)")
    sp.add_argument("--live", type=_port, nargs="?", const=8765, metavar="PORT",
                    help="serve the live view to Foxglove Studio on ws://127.0.0.1:PORT "
                         "(default 8765)")
    sp.add_argument("--roles", type=parse_members, metavar="ROLE[:IDS],...",
                    help="start only these members here, e.g. world,leader,recorder or agent:1-2")
    sp.add_argument("--connect", metavar="ENDPOINT",
                    help="join the run's router on another host (swarm router) instead of "
                         "opening one")
    sp.add_argument("--secrets", type=Path, metavar="DIR",
                    help="the run's credentials, made by `swarm secrets` (several hosts)")
    sp.add_argument("--certs", type=Path, metavar="DIR",
                    help="the run's certificates, made by `swarm certs`: mutual TLS")
    sp.add_argument("--insecure", action="store_true",
                    help="no credentials and no access rules (anyone on the host can join and "
                         "say anything): only to measure what they cost")

    sp = add("certs", cmd_certs, "make a run's CA and certificates, for mutual TLS across hosts")
    _run_files_arguments(sp)
    sp.add_argument("--host", action="append", default=[], metavar="HOST",
                    help="an address or name clients reach the router by (repeatable; "
                         "default 127.0.0.1 and localhost)")

    sp = add("secrets", cmd_secrets, "make a run's credentials, for runs across hosts")
    _run_files_arguments(sp)

    sp = add("router", cmd_router, "a standalone router for a run across hosts")
    sp.add_argument("config", help=CONFIG_HELP)
    add_override_arguments(sp)
    sp.add_argument("--listen", required=True, metavar="ENDPOINT", help="e.g. tcp/0.0.0.0:7447")
    sp.add_argument("--run-id", required=True, type=run_id, help=RUN_ID_HELP)
    who = sp.add_mutually_exclusive_group(required=True)
    who.add_argument("--secrets", type=Path, metavar="DIR",
                     help="the run's secrets (`swarm secrets`): the router needs its dictionary")
    who.add_argument("--certs", type=Path, metavar="DIR",
                     help="the run's certificates (`swarm certs`): mutual TLS, tls/ endpoint")
    sp.add_argument("--zenoh-config", metavar="FILE",
                    help="a Zenoh config file (json5) for the router")
    sp = add("acl", cmd_acl, "print the run's Zenoh access rules as a router config (zenohd -c)")
    sp.add_argument("config", help=CONFIG_HELP)
    sp.add_argument("--run-id", required=True, type=run_id,
                    help="the rules hold for swarm/<run-id>/ only")

    for spec in {s.name: s for s in ROLES}.values():  # the world has one entry per plant
        # Listed for `swarm --help`; `swarm.cli.main` hands the arguments to the module.
        add(spec.name, None, f"one {spec.name} process (python -m {spec.module}; --help there)",
            add_help=False)
