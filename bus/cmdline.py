"""The role command line, spelled once: :class:`RoleArgs` parses it and writes it.

``python -m <role> CONFIG --connect EP --run-id R --id N [session options]`` is what every
role process takes (:func:`bus.args.role_main` parses it), what ``swarm up`` starts each
role with and what the benchmark starts its bare baseline with (``bench.bare``: a plan where
a role takes its config, and no session options). One dataclass holds it, adds it to a
parser (:meth:`RoleArgs.add_arguments`), reads it back (:meth:`RoleArgs.of`) and turns it
into an argv (:meth:`RoleArgs.argv`), so the three cannot drift apart. Only the standard
library: the bare baseline imports it.
"""

from __future__ import annotations

import argparse
import signal
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["RUN_ID_HELP", "RoleArgs"]

RUN_ID_HELP = "the run's id: its keys live under swarm/<run-id>/"


def _signal(name: str) -> signal.Signals:
    try:
        return signal.Signals[name if name.startswith("SIG") else f"SIG{name}"]
    except KeyError:
        raise argparse.ArgumentTypeError(f"unknown signal {name!r}") from None


@dataclass(frozen=True)
class RoleArgs:
    """Where a role process finds its run, which instance it is, and how it joins: the
    arguments every role takes, typed."""

    endpoint: str
    """``--connect``: the Zenoh endpoint of the run's router."""
    run_id: str
    id: int = 0
    input: str = ""
    """The first positional argument: the config (a role) or the plan (the bare baseline)."""
    parent_pid: int | None = None
    """Die with this process (its launcher), by :attr:`death_signal` (hidden arguments)."""
    death_signal: signal.Signals = signal.SIGKILL
    zenoh_config_file: str | None = None
    """``--zenoh-config``: a Zenoh config file, the config's ``[zenoh]`` table on top."""
    credentials: str | None = None
    """This role's user and password for the run's router (a 0600 file, bus.access)."""
    certs: str | None = None
    """The run's certificates directory: mutual TLS, this role by its own certificate."""
    router: str | None = None
    """Be the run's router, listening on ``endpoint``, with the Zenoh settings in this JSON
    file (who may connect, the access rules: written by ``swarm up``)."""
    connect_timeout: float = 0.0
    """Keep trying to reach the router for this long (0: fail at once)."""
    config_sha256: str | None = None
    """Refuse to join unless the config's digest (``swarm.config.model.config_digest``: its
    bytes, and a ``[controller]``'s source) is this."""
    overrides: tuple[str, ...] = ()
    """``--set PATH=VALUE`` each: config fields set on the launcher's command line, which the
    role sets on the file's document as the launcher did (and the digest covers)."""
    controller_dir: str | None = None
    """The directory a ``[controller]`` file is relative to: the checked config's own (the
    launcher's roles read a copy of the config, in the run directory; hidden)."""

    @staticmethod
    def add_arguments(p: argparse.ArgumentParser, *, first: str = "config",
                      first_help: str | None = None,
                      id_help: str = "this instance's id (0: a run has one)",
                      run_id_type: Callable[[str], str] = str,
                      death_signal: signal.Signals = signal.SIGKILL,
                      session: bool = False) -> None:
        """Add the role command line to ``p``: its input (``first``), where the run is, which
        instance it is, (hidden: the launcher's) whom to die with and by which signal, and
        with ``session`` how its session joins the run."""
        p.add_argument(first, help=first_help)
        p.add_argument("--connect", required=True, metavar="ENDPOINT",
                       help="Zenoh endpoint of the run's router, e.g. tcp/127.0.0.1:7447")
        p.add_argument("--run-id", required=True, type=run_id_type, help=RUN_ID_HELP)
        p.add_argument("--id", type=int, default=0, help=id_help)
        p.add_argument("--parent-pid", type=int, help=argparse.SUPPRESS)
        p.add_argument("--death-signal", type=_signal, default=death_signal,
                       help=argparse.SUPPRESS)
        if not session:
            return
        p.add_argument("--zenoh-config", metavar="FILE",
                       help="a Zenoh config file (json5), the config's [zenoh] table applied "
                            "on top")
        p.add_argument("--certs", metavar="DIR",
                       help="the run's certificates (`swarm certs`): mutual TLS with the router")
        p.add_argument("--credentials", metavar="FILE",
                       help="this role's user/password for the run's router (a file only its "
                            "owner can read; `swarm up` makes one per role)")
        p.add_argument("--router", metavar="FILE",
                       help="be the run's router, listening on the --connect endpoint, with the "
                            "Zenoh settings in FILE (JSON; `swarm up` writes it)")
        p.add_argument("--connect-timeout", type=float, default=0.0, metavar="S",
                       help="keep trying to reach the router for S seconds (default: fail at "
                            "once)")
        p.add_argument("--config-sha256", metavar="HEX",
                       help="refuse to join unless the config's bytes have this SHA-256 "
                            "(swarm up gives every role the one it checked)")
        p.add_argument("--set", action="append", default=[], metavar="PATH=VALUE",
                       help="a config field set on the launcher's command line (swarm up "
                            "passes each on)")
        p.add_argument("--controller-dir", metavar="DIR", help=argparse.SUPPRESS)

    @classmethod
    def of(cls, ns: argparse.Namespace, first: str = "config") -> RoleArgs:
        """The arguments :meth:`add_arguments` parsed into ``ns`` (the session's options, when
        it added none, at their defaults)."""
        return cls(endpoint=ns.connect, run_id=ns.run_id, id=ns.id, input=getattr(ns, first),
                   parent_pid=ns.parent_pid, death_signal=ns.death_signal,
                   zenoh_config_file=getattr(ns, "zenoh_config", None),
                   credentials=getattr(ns, "credentials", None),
                   certs=getattr(ns, "certs", None), router=getattr(ns, "router", None),
                   connect_timeout=getattr(ns, "connect_timeout", 0.0),
                   config_sha256=getattr(ns, "config_sha256", None),
                   overrides=tuple(getattr(ns, "set", ())),
                   controller_dir=getattr(ns, "controller_dir", None))

    def argv(self) -> list[str]:
        """The command line :meth:`add_arguments` parses back into these arguments (an
        option at its default is left out)."""
        out = [self.input, "--connect", self.endpoint, "--run-id", self.run_id,
               "--id", str(self.id)]
        if self.parent_pid is not None:
            out += ["--parent-pid", str(self.parent_pid), "--death-signal",
                    self.death_signal.name]
        options = {"--zenoh-config": self.zenoh_config_file, "--credentials": self.credentials,
                   "--certs": self.certs, "--router": self.router,
                   "--config-sha256": self.config_sha256,
                   "--controller-dir": self.controller_dir,
                   "--connect-timeout": str(self.connect_timeout) if self.connect_timeout
                   else None}
        for flag, value in options.items():
            if value is not None:
                out += [flag, value]
        for text in self.overrides:
            out += ["--set", text]
        return out
