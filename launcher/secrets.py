"""A run's members and their secrets: who is in the run, their credentials, the router's rules.

One host: ``swarm up`` makes them in ``<out>/secrets`` and removes them after the run.
Several hosts: ``swarm secrets CONFIG --run-id ID -o DIR`` makes them once; the operator
copies to each host the files of the roles it runs (and the dictionary to the router's),
and every ``swarm up --connect`` and ``swarm router`` is given ``--secrets DIR``. Or, with
mutual TLS instead of passwords, ``swarm certs`` (:mod:`launcher.certs`) and ``--certs DIR``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from bus.access import acl, dictionary, new_credentials, router_auth, tls_router, username
from swarm.config.model import Config
from swarm.wire.keys import Member

from .registry import RoleSpec

__all__ = ["LAUNCHER", "OBSERVER", "Plan", "credentials_file", "members", "plan_of", "profiles",
           "router_overrides", "write_secrets"]

OBSERVER: Member = ("observer", 0)
"""A read-only member whose credentials tools and tests use to watch a run."""
LAUNCHER: Member = ("launcher", 0)
"""``swarm up`` itself: it watches the run as an observer does and reports, as its own
events, the process faults it injects."""

Plan = list[tuple[RoleSpec, int]]
"""Every role instance of a run, in start order."""


def plan_of(cfg: Config, roles: Sequence[RoleSpec], record: bool = True, live: bool = False
            ) -> Plan:
    """The run's role instances: the recorder only when recording, the live view only live."""
    return [(spec, i) for spec in roles
            if (record or not spec.recorder) and (live or not spec.live) for i in spec.ids(cfg)]


def members(plan: Plan) -> list[Member]:
    """The plan's members, the launcher and the observer: who may join the run."""
    return [(spec.name, i) for spec, i in plan] + [LAUNCHER, OBSERVER]


def profiles(plan: Plan) -> dict[str, str]:
    """Each role's access profile (``bus.access.PROFILES``)."""
    return {spec.name: spec.profile for spec, _ in plan}


def credentials_file(directory: Path, member: Member) -> Path:
    """Where ``member``'s credentials are in a secrets ``directory``."""
    return directory / f"{username(*member)}.json"


def write_secrets(plan: Plan, directory: Path) -> None:
    """Fresh credentials for every member, one 0600 file each, and the router's dictionary,
    in a new directory only the user can enter."""
    directory.mkdir(mode=0o700, parents=True)
    creds = new_credentials(members(plan))
    for member, cred in creds.items():
        cred.write(credentials_file(directory, member))
    router_auth(creds, directory)


def router_overrides(cfg: Config, run_id: str, plan: Plan, *, secrets: Path | None = None,
                     certs: Path | None = None) -> dict[str, Any]:
    """A router's Zenoh settings for the run: who may connect (the dictionary in ``secrets``,
    or mutual TLS with the certificates in ``certs``), and the access rules (default deny)
    of the plan's members."""
    auth = tls_router(certs) if certs is not None else dictionary(secrets or Path("."))
    return auth | {"access_control": acl(cfg, run_id, members(plan), profiles(plan),
                                         tls=certs is not None)}
