"""What ``swarm up`` decides before any process starts: the run's plan.

Its id, directory and endpoint, which members the run has and which this host starts, where
the router lives, how each member proves it belongs, and each member's whole command line
(the role command line, :class:`bus.cmdline.RoleArgs`, plus what its
:class:`~launcher.registry.RoleSpec` builds).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bus.access import client_auth, read_credentials, tls_client
from bus.cmdline import RoleArgs
from bus.session import free_port
from swarm.config.model import Config, config_digest
from swarm.config.overrides import Override
from swarm.wire.keys import Keys, Member, new_run_id

from .registry import Launching, RoleSpec
from .secrets import LAUNCHER, credentials_file, plan_of

__all__ = ["LaunchError", "RunPlan", "UpOptions"]


class LaunchError(Exception):
    """The run cannot start (its output directory, say); the message says why."""


@dataclass(frozen=True)
class UpOptions:
    """``swarm up``'s options (its command line, or a caller of :func:`launcher.up.up`)."""

    config_path: Path
    config_bytes: bytes | None = None
    """The bytes the config was validated from (None: read from ``config_path`` now); every
    role runs exactly these, from the copy in the run's directory (:attr:`RunPlan.config`)."""
    out_dir: Path | None = None
    run_id: str | None = None
    zenoh_config_file: str | None = None
    progress: bool | None = None
    startup_timeout: float = 60.0
    record: bool = True
    roles: list[Member] | None = None
    """The members to start on this host (None: every member of the run)."""
    connect: str | None = None
    """The run's router, elsewhere (None: this launcher opens it)."""
    secrets_dir: Path | None = None
    """The run's secrets, made by ``swarm secrets`` (None: made for this run, removed after)."""
    certs_dir: Path | None = None
    """The run's certificates (``swarm certs``): mutual TLS instead of passwords."""
    insecure: bool = False
    """No credentials and no access rules on this launcher's router (to measure their cost)."""
    live: int | None = None
    """Serve the live view (Foxglove WebSocket) on this port (0: a free one; None: no)."""
    overrides: tuple[Override, ...] = ()
    """``--set``, ``--seed``, ``--duration``: set on the config file's document; every role
    is given them with the file and checks both (:func:`swarm.config.model.config_digest`)."""


class RunPlan:
    """The run as planned: its members in start order, this host's share, its files."""

    def __init__(self, cfg: Config, opts: UpOptions, roles: Sequence[RoleSpec]) -> None:
        self.cfg, self.opts = cfg, opts
        self.run_id = opts.run_id or new_run_id()
        self.keys = Keys(self.run_id)
        self.out = opts.out_dir or Path("runs") / f"{opts.config_path.stem}-{self.run_id}"
        scheme = "tls" if opts.certs_dir else "tcp"
        self.endpoint = opts.connect or f"{scheme}/127.0.0.1:{free_port()}"
        self.plan = plan_of(cfg, roles, opts.record, opts.live is not None)
        here = None if opts.roles is None else set(opts.roles)
        planned = [(s.name, i) for s, i in self.plan]
        stray = [] if here is None else sorted(here - set(planned))
        # A registry role this run has none of (a leader without [[leaders]], the recorder
        # with --no-record) is nothing to start; any other stray member is a mistake.
        absent = {s.name for s in roles} - {n for n, _ in planned}
        wrong = [(n, i) for n, i in stray if n not in absent]
        if wrong:
            raise LaunchError(
                f"--roles: {', '.join(f'{n}:{i}' for n, i in wrong)} not in this run (its "
                f"members: {', '.join(f'{n}:{i}' for n, i in planned)})")
        self.local = [(s, i) for s, i in self.plan if here is None or (s.name, i) in here]
        """The plan's members this launcher starts."""
        self.secrets = opts.secrets_dir or self.out / "secrets"
        self.router_file = self.out / "roles" / "router.json"
        """The Zenoh settings of the router the clock opens (when :attr:`clock_routes`)."""
        self.config = self.out / "config.toml"
        """The checked config's bytes, the file every role of this host reads."""
        self.config_bytes = (opts.config_bytes if opts.config_bytes is not None
                             else opts.config_path.read_bytes())
        self.log_path = self.out / "log.mcap"
        self.traj_path = self.out / "trajectory.npz"
        """The run's trajectory: saved by its :attr:`keeper`."""
        recorders = [(s, i) for s, i in self.plan if s.recorder]
        clocks = [(s, i) for s, i in self.plan if s.clock]
        keepers = [(s.name, i) for s, i in recorders or clocks]
        self.keeper: Member | None = keepers[0] if keepers else None
        """The one member that keeps the run and saves :attr:`traj_path`: the recorder (what
        its log holds), or with nothing recording the clock (what it published and heard)."""
        awaited = [(s.name, i) for s, i in self.plan if not s.clock and s.name != "agent"]
        if self.clock_routes:
            awaited.append(LAUNCHER)  # it joins only once the clock's router is up
        self.launching = Launching(log=self.log_path, trajectory=self.traj_path,
                                   recording=bool(recorders), awaited=tuple(awaited),
                                   startup_timeout=opts.startup_timeout, live_port=opts.live)
        """What the roles are told (agents are awaited by the clock from the config)."""

    @property
    def clock_routes(self) -> bool:
        """One host: the clock started here is the run's router (else this launcher is, or a
        router elsewhere)."""
        return self.opts.connect is None and any(s.clock for s, _ in self.local)

    @property
    def own_secrets(self) -> bool:
        """This launcher made the run's secrets (and removes them after the run)."""
        return (self.opts.secrets_dir is None and self.opts.certs_dir is None
                and not self.opts.insecure)

    @property
    def records(self) -> bool:
        """This host runs the recorder: the run's log is here."""
        return any(spec.recorder for spec, _ in self.local)

    def name(self, spec: RoleSpec, i: int) -> str:
        """"world", "agent 3": the spec's name, with the id where the role has several."""
        return spec.name if spec.ids(self.cfg) == [0] else f"{spec.name} {i}"

    def expected_tokens(self) -> set[str]:
        """The liveliness token of every member of the run (on any host)."""
        return {self.keys.alive(spec.name, i) for spec, i in self.plan}

    def command(self, spec: RoleSpec, i: int) -> list[str]:
        """The whole command line that starts member (``spec``, ``i``) on this host."""
        router = self.clock_routes and spec.clock
        role = RoleArgs(
            endpoint=self.endpoint, run_id=self.run_id, id=i, input=str(self.config),
            config_sha256=config_digest(self.cfg, self.config_bytes, self.opts.overrides),
            overrides=tuple(o.text for o in self.opts.overrides),
            controller_dir=None if self.cfg.controller is None
            else str(self.opts.config_path.parent.resolve()),
            parent_pid=os.getpid(), death_signal=spec.death_signal,
            zenoh_config_file=self.opts.zenoh_config_file,
            router=str(self.router_file) if router else None,
            connect_timeout=self.opts.startup_timeout if self.clock_routes and not router
            else 0.0,
            **({} if router else self._auth((spec.name, i))))
        return [sys.executable, "-m", spec.module, *role.argv(), *spec.arguments(self.launching)]

    def _auth(self, member: Member) -> dict[str, str]:
        """How a member proves it belongs to the run: its certificates, or its password."""
        if self.opts.insecure:
            return {}
        if self.opts.certs_dir is not None:
            return {"certs": str(self.opts.certs_dir)}
        return {"credentials": str(credentials_file(self.secrets, member))}

    def launcher_auth(self) -> dict[str, Any]:
        """This launcher's own session (a client of a router it does not host)."""
        if self.opts.insecure:
            return {}
        if self.opts.certs_dir is not None:
            return tls_client(self.opts.certs_dir, LAUNCHER)
        return client_auth(read_credentials(credentials_file(self.secrets, LAUNCHER)))
