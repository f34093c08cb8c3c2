"""Who may join a run and what each member may say: credentials and access-control rules.

The trust model. Nothing on the bus is trusted because it arrived; the run's router is the
one place that decides. It admits a session only with a user name and password of this run
(Zenoh ``transport/auth/usrpwd``): :func:`new_credentials` draws a fresh random password for
every role instance, :func:`router_auth` gives the router their dictionary and
:func:`client_auth` a role its own pair, each kept in a file only its owner can read
(mode 0600), so another user of the host cannot join nor read a password. Once admitted, a
member may only do what its role owns in the config (Zenoh ``access_control``, default deny,
checked by the router per user name, built by :func:`acl`): it publishes and hears the keys
:data:`swarm.wire.keys.ROUTES` gives its role (agent *i* its own command, poses and status,
its own state and the reference of the leader it follows; the world each robot's state, the
clock, every command; the leader the references, the clock), the recorder hears everything
and publishes only its events. Of the liveliness tokens, the agents watch the agents' (a
follower, the leader's too), the world and the recorder everyone's.

Every member also publishes its own ``event/<role>/<id>`` and declares its own liveliness
token ``alive/<role>/<id>``, nothing else under ``alive/``. All keys are under
``swarm/<run_id>/``: a member of one run has no rights in another run on the same router.

Zenoh's rules are subtle (a put is checked on ingress and on egress; a rule covers only the
key expressions it includes; every member must be told of the run's subscriptions): how
Zenoh 1.10 applies them, as measured, is in docs/benchmarks.md ("Zenoh's access control").

User names are ``<role>-<id>`` for every role instance (``agent-3``, ``world-0``).
"""

from __future__ import annotations

import json
import os
import re
import secrets
import stat
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swarm.config.model import Config
from swarm.wire.keys import ROUTES, Keys, Member, Names, Reach, Route, run_id_problem

__all__ = [
    "DICTIONARY_FILE",
    "PROFILES",
    "AccessError",
    "Credentials",
    "acl",
    "acl_json5",
    "cert_files",
    "client_auth",
    "dictionary",
    "new_credentials",
    "read_credentials",
    "router_auth",
    "tls_client",
    "tls_router",
    "username",
    "write_private",
]

_ROLE_NAME = re.compile(r"[A-Za-z0-9_]+")
_USRPWD = "transport/auth/usrpwd"
DICTIONARY_FILE = "usrpwd.txt"
"""The router's user/password dictionary, in the directory given to :func:`router_auth`."""


class AccessError(Exception):
    """Credentials or rules that cannot be made or used; the message is one line."""


def username(name: str, rid: int) -> str:
    """The user name of role instance (name, id): ``<name>-<id>``, e.g. ``agent-3``."""
    if not _ROLE_NAME.fullmatch(name) or rid < 0:
        raise AccessError(f"{name}:{rid}: a role name is letters, digits and _; an id is >= 0")
    return f"{name}-{rid}"


@dataclass(frozen=True)
class Credentials:
    """What one role instance shows the router to join the run."""

    user: str
    password: str = field(repr=False)

    def write(self, path: str | Path) -> None:
        """Write them to a new file only the user can read (0600, never more, not even
        while it is written); raises :class:`AccessError` if it cannot, or exists."""
        doc = {"user": self.user, "password": self.password}
        write_private(Path(path), json.dumps(doc) + "\n")


def new_credentials(members: Iterable[Member]) -> dict[Member, Credentials]:
    """A user name and a fresh random password for every role instance of a run."""
    return {m: Credentials(username(*m), secrets.token_urlsafe(32)) for m in members}


def read_credentials(path: str | Path) -> Credentials:
    """The credentials a role was given; :class:`AccessError` if the file is missing,
    readable by other users, or not a credentials file."""
    p = Path(path)
    try:
        with p.open("rb") as f:
            mode = stat.S_IMODE(os.fstat(f.fileno()).st_mode)
            data = f.read()
    except OSError as err:
        raise AccessError(f"{p}: cannot read the credentials ({err.strerror})") from None
    if mode & 0o077:
        raise AccessError(f"{p}: mode {mode:04o} lets other users read the credentials "
                          f"(chmod 600 it)")
    try:
        doc = json.loads(data)
    except ValueError:
        doc = None
    if not (isinstance(doc, dict) and doc.keys() == {"user", "password"}
            and all(isinstance(v, str) and v for v in doc.values())):
        raise AccessError(f"{p}: not a credentials file (JSON with a user and a password)")
    return Credentials(doc["user"], doc["password"])


def router_auth(creds: dict[Member, Credentials], directory: str | Path) -> dict[str, Any]:
    """Write the router's user/password dictionary (0600) into ``directory`` and return the
    router's Zenoh config overrides: only these users can open a session on it."""
    path = Path(directory).absolute() / DICTIONARY_FILE
    write_private(path, "".join(f"{c.user}:{c.password}\n" for c in creds.values()))
    return dictionary(directory)


def dictionary(directory: str | Path) -> dict[str, Any]:
    """The router's Zenoh config overrides for the dictionary :func:`router_auth` wrote."""
    return {f"{_USRPWD}/dictionary_file": str(Path(directory).absolute() / DICTIONARY_FILE)}


_TLS = "transport/link/tls"
CA_FILE = "ca.pem"
"""The run's certificate authority, in a certificates directory (``swarm certs``)."""
ROUTER = "router"
"""The router's certificate and key are ``router.pem`` and ``router.key``."""


def cert_files(directory: str | Path, name: str) -> tuple[Path, Path]:
    """(certificate, private key) of ``name`` (a user name, or :data:`ROUTER`)."""
    d = Path(directory).absolute()
    return d / f"{name}.pem", d / f"{name}.key"


def tls_client(directory: str | Path, member: Member) -> dict[str, Any]:
    """A member's Zenoh overrides for mutual TLS: its certificate (common name = its user
    name) and key, and the run's CA, by which it checks the router."""
    cert, key = cert_files(directory, username(*member))
    for path in (cert, key):
        if not path.is_file():
            raise AccessError(f"{path}: no such file (made by `swarm certs`)")
    return {f"{_TLS}/root_ca_certificate": str(Path(directory).absolute() / CA_FILE),
            f"{_TLS}/connect_certificate": str(cert), f"{_TLS}/connect_private_key": str(key),
            f"{_TLS}/enable_mtls": True}


def tls_router(directory: str | Path) -> dict[str, Any]:
    """The router's Zenoh overrides for mutual TLS: only a client whose certificate the run's
    CA signed can connect, and the access rules know it by its certificate's common name."""
    cert, key = cert_files(directory, ROUTER)
    if not key.is_file():
        raise AccessError(f"{key}: no such file (made by `swarm certs`)")
    return {f"{_TLS}/root_ca_certificate": str(Path(directory).absolute() / CA_FILE),
            f"{_TLS}/listen_certificate": str(cert), f"{_TLS}/listen_private_key": str(key),
            f"{_TLS}/enable_mtls": True}


def client_auth(cred: Credentials) -> dict[str, Any]:
    """A role's Zenoh config overrides to join the run's router as ``cred.user``."""
    return {f"{_USRPWD}/user": cred.user, f"{_USRPWD}/password": cred.password}


def write_private(path: Path, text: str) -> None:
    """Write ``text`` to a new file only its owner can read (0600); refuses to replace one."""
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except OSError as err:
        raise AccessError(f"{path}: cannot create ({err.strerror})") from None
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        os.fchmod(fd, 0o600)  # a umask may have taken the owner's own bits too
        f.write(text)


# -- access control ---------------------------------------------------------------------------


@dataclass(frozen=True)
class _Grants:
    """What one role instance may do besides its own event and token (full keys)."""

    put: list[str]
    """Keys it publishes."""
    hear: list[str]
    """Key expressions it may subscribe to, and receive publications on."""
    watch: list[str] = field(default_factory=list)
    """Key expressions of the liveliness tokens it may watch."""
    query: list[str] = field(default_factory=list)
    """Key expressions it may query (and hear the replies of)."""


def _keys(route: Route, reach: Reach, cfg: Config, keys: Keys, rid: int) -> list[str]:
    """The keys of ``route``'s topic a member of id ``rid`` reaches (:class:`Reach`)."""
    kind = route.kind
    if reach is Reach.ANY or route.names is Names.NOTHING:
        return [keys.of(kind, "*")]
    if reach is Reach.OWN:
        return [keys.of(kind, rid)]
    if reach is Reach.FOLLOWED:
        lv = cfg.leader_of(rid)
        return [] if lv is None else [keys.of(kind, lv.id)]
    ids = [lv.id for lv in cfg.leaders] if route.names is Names.LEADER else cfg.robot_ids
    return [keys.of(kind, i) for i in ids]


def _routed(name: str, cfg: Config, keys: Keys, rid: int, watch: list[str]) -> _Grants:
    """What :data:`ROUTES` gives role ``name``'s member ``rid`` to put and hear."""
    put = [k for r in ROUTES if r.by == name and (cfg.realism.plant or not r.realism)
           for k in _keys(r, r.put, cfg, keys, rid)]
    hear = [k for r in ROUTES for role, reach in r.heard if role == name
            for k in _keys(r, reach, cfg, keys, rid)]
    return _Grants(put=put, hear=hear, watch=watch)


def _agent(cfg: Config, keys: Keys, i: int) -> _Grants:
    if i not in cfg.robot_ids:
        raise AccessError(f"agent:{i}: robot {i} is not in the config")
    # A follower watches the leader's token: it does not wait for a gone leader.
    leader = [] if cfg.leader_of(i) is None else [keys.alive_all("leader")]
    return _routed("agent", cfg, keys, i, [keys.alive_all("agent"), *leader])


def _world(cfg: Config, keys: Keys, rid: int) -> _Grants:
    return _routed("world", cfg, keys, rid, [keys.all_alive])


def _leader(cfg: Config, keys: Keys, rid: int) -> _Grants:
    return _routed("leader", cfg, keys, rid, [])


def _recorder(cfg: Config, keys: Keys, rid: int) -> _Grants:
    return _Grants(put=[], hear=[keys.everything], watch=[keys.all_alive])


def _observer(cfg: Config, keys: Keys, rid: int) -> _Grants:
    """A read-only member for tools and tests: what the recorder hears, plus the router's
    admin space (who subscribes to what, Zenoh's own view)."""
    return _Grants(put=[], hear=[keys.everything], watch=[keys.all_alive],
                   query=["@/**"])


PROFILES: dict[str, Callable[[Config, Keys, int], _Grants]] = {
    "launcher": _observer,  # and its own events: the process faults it injects
    "agent": _agent,
    "world": _world,
    "leader": _leader,
    "recorder": _recorder,
    "observer": _observer,
}
"""The rights a role may be given; a role takes the profile of its name unless told another
(a hardware bridge standing in for the world takes the world's)."""


def _rule(rid: str, message: str, flow: str, key_exprs: list[str]) -> dict[str, Any]:
    return {"id": rid, "permission": "allow", "messages": [message], "flows": [flow],
            "key_exprs": key_exprs}


def acl(cfg: Config, run_id: str, members: Iterable[Member],
        profiles: Mapping[str, str] | None = None, *, tls: bool = False) -> dict[str, Any]:
    """The value of the router's Zenoh ``access_control``: default deny, and for each member
    (a subject by its user name, or with ``tls`` by its certificate's common name, the same
    string) only what its role owns in this run. ``profiles`` maps a role name to the
    :data:`PROFILES` entry it takes (default: its own name)."""
    if (problem := run_id_problem(run_id)) is not None:
        raise AccessError(problem)
    keys = Keys(run_id)
    rules: list[dict[str, Any]] = []
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    for name, rid in dict.fromkeys(members):
        grants_of = PROFILES.get((profiles or {}).get(name, name))
        if grants_of is None:
            raise AccessError(f"{name}:{rid}: no access rules for role {name!r}")
        g = grants_of(cfg, keys, rid)
        user = username(name, rid)
        mine = [
            _rule(f"{user}:put", "put", "ingress", [*g.put, keys.event(name, rid)]),
            # A client filters its publications by the subscribers it has been told of, and a
            # rule covers only declarations it includes (a recorder's `**`, an agent's
            # `pose/3/4/*`): every member is told of every subscription of the run.
            _rule(f"{user}:matching", "declare_subscriber", "egress", [keys.everything]),
            _rule(f"{user}:subscribe", "declare_subscriber", "ingress", g.hear),
            _rule(f"{user}:receive", "put", "egress", g.hear),
            _rule(f"{user}:token", "liveliness_token", "ingress", [keys.alive(name, rid)]),
            _rule(f"{user}:watch", "declare_liveliness_subscriber", "ingress", g.watch),
            _rule(f"{user}:hear-tokens", "liveliness_token", "egress", g.watch),
            _rule(f"{user}:query", "query", "ingress", g.query),
            _rule(f"{user}:replies", "reply", "egress", g.query),
        ]
        mine = [r for r in mine if r["key_exprs"]]  # Zenoh refuses a rule without keys
        rules += mine
        subjects.append({"id": user, ("cert_common_names" if tls else "usernames"): [user]})
        policies.append({"id": user, "subjects": [user], "rules": [r["id"] for r in mine]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}


def acl_json5(cfg: Config, run_id: str, members: Iterable[Member],
              profiles: Mapping[str, str] | None = None) -> str:
    """A Zenoh config for ``zenohd -c FILE``: router mode and :func:`acl`'s rules; the
    operator adds the endpoints and the dictionary :func:`router_auth` wrote."""
    doc = {"mode": "router", "access_control": acl(cfg, run_id, members, profiles)}
    header = [
        f"// Zenoh router config of swarm run {run_id}: only the run's roles may join, each",
        "// may only say what it owns (generated by bus.access). Add where to listen and the",
        "// run's user/password dictionary (without it no user matches and all is denied):",
        "//   listen: { endpoints: [\"tcp/0.0.0.0:7447\"] },",
        "//   transport: { auth: { usrpwd: {",
        f"//     dictionary_file: \"/path/to/{DICTIONARY_FILE}\" }} }} }},",
    ]
    return "\n".join(header) + "\n" + json.dumps(doc, indent=2) + "\n"
