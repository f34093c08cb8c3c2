"""bus.access: credential files, and the rules enforced by a real Zenoh router on loopback.

A message that must *not* arrive is checked without sleeping: the test first makes sure the
receivers' subscriptions are in place (an allowed sentinel put until it is heard), then sends
the forbidden message, then the sentinel again on the same path (same sender, same router,
same receivers). Zenoh delivers one path in order, so once the sentinel is heard the
forbidden message would have been heard before it.
"""

from __future__ import annotations

import json
import os
import stat
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import zenoh

from bus.access import (
    DICTIONARY_FILE,
    AccessError,
    Credentials,
    acl,
    acl_json5,
    client_auth,
    new_credentials,
    read_credentials,
    router_auth,
    username,
)
from bus.session import SessionError, free_port, open_session, zenoh_config
from swarm.config.model import Config, load_config
from swarm.wire.keys import Keys, Member

from ..conftest import CONFIGS

CONFIG = CONFIGS / "two_leaders.toml"
RUN = "acl-test"
MEMBERS: list[Member] = [("world", 0), ("leader", 0), ("recorder", 0),
                         ("agent", 1), ("agent", 2), ("agent", 3)]
TIMEOUT = 5.0
BLOCK = zenoh.CongestionControl.BLOCK
keys = Keys(RUN)


@pytest.fixture(scope="module")
def cfg() -> Config:
    return load_config(CONFIG)


# -- credential files -------------------------------------------------------------------------


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def test_user_names_and_passwords() -> None:
    creds = new_credentials(MEMBERS)
    assert creds[("agent", 3)].user == "agent-3"
    assert creds[("world", 0)].user == "world-0"
    passwords = {c.password for c in creds.values()}
    assert len(passwords) == len(MEMBERS)
    assert min(len(p) for p in passwords) >= 32
    assert creds[("agent", 3)].password not in repr(creds[("agent", 3)])
    for name, rid in [("bad:name", 0), ("a-b", 1), ("agent", -1)]:
        with pytest.raises(AccessError):
            username(name, rid)


def test_files_are_private_whatever_the_umask(tmp_path: Path) -> None:
    creds = new_credentials(MEMBERS)
    old = os.umask(0)
    try:
        creds[("agent", 1)].write(tmp_path / "agent-1.json")
        overrides = router_auth(creds, tmp_path)
    finally:
        os.umask(old)
    dictionary = Path(overrides["transport/auth/usrpwd/dictionary_file"])
    assert dictionary == tmp_path / DICTIONARY_FILE
    assert _mode(tmp_path / "agent-1.json") == 0o600
    assert _mode(dictionary) == 0o600
    assert dictionary.read_text().splitlines() == [f"{c.user}:{c.password}"
                                                   for c in creds.values()]
    assert read_credentials(tmp_path / "agent-1.json") == creds[("agent", 1)]
    with pytest.raises(AccessError, match="cannot create"):
        creds[("agent", 1)].write(tmp_path / "agent-1.json")  # never over an existing file


def test_read_credentials_rejects_an_open_missing_or_bad_file(tmp_path: Path) -> None:
    path = tmp_path / "c.json"
    Credentials("agent-1", "pw").write(path)
    path.chmod(0o644)
    with pytest.raises(AccessError) as err:
        read_credentials(path)
    assert "\n" not in str(err.value)
    assert "0644" in str(err.value) and str(path) in str(err.value)
    with pytest.raises(AccessError, match="cannot read"):
        read_credentials(tmp_path / "missing.json")
    for text in ["not json", '{"user": "agent-1"}', '{"user": "", "password": "x"}', "[1]"]:
        bad = tmp_path / f"bad-{uuid.uuid4().hex}"
        bad.write_text(text)
        bad.chmod(0o600)
        with pytest.raises(AccessError, match="not a credentials file"):
            read_credentials(bad)


# -- the generated rules ----------------------------------------------------------------------


def test_acl_refuses_what_it_cannot_scope(cfg: Config) -> None:
    with pytest.raises(AccessError, match="no access rules"):
        acl(cfg, RUN, [("bridge", 0)])
    with pytest.raises(AccessError, match="robot 9"):
        acl(cfg, RUN, [("agent", 9)])
    with pytest.raises(AccessError, match="run id"):
        acl(cfg, "*", MEMBERS)  # would grant rights in every run


def test_acl_json5_is_the_router_config(cfg: Config) -> None:
    text = acl_json5(cfg, RUN, MEMBERS)
    body = "\n".join(line for line in text.splitlines() if not line.startswith("//"))
    assert json.loads(body) == {"mode": "router", "access_control": acl(cfg, RUN, MEMBERS)}
    # Zenoh's own parser (zenohd's) accepts it and reads the same rules back.
    parsed = json.loads(zenoh.Config.from_json5(text).get_json("access_control"))
    for subject in parsed["subjects"]:
        for unset in [k for k, v in subject.items() if v is None]:
            del subject[unset]
    assert parsed == acl(cfg, RUN, MEMBERS)


# -- a real router ----------------------------------------------------------------------------


class Inbox:
    """What some subscribers (or token watchers) heard, in arrival order."""

    def __init__(self) -> None:
        self._got: list[tuple[str, bytes]] = []
        self._cv = threading.Condition()

    def _add(self, key: str, payload: bytes) -> None:
        with self._cv:
            self._got.append((key, payload))
            self._cv.notify_all()

    def on_sample(self, sample: zenoh.Sample) -> None:
        self._add(str(sample.key_expr), sample.payload.to_bytes())

    def on_token(self, sample: zenoh.Sample) -> None:
        self._add(str(sample.key_expr),
                  b"alive" if sample.kind == zenoh.SampleKind.PUT else b"gone")

    @property
    def got(self) -> list[tuple[str, bytes]]:
        with self._cv:
            return list(self._got)

    def heard_keys(self) -> set[str]:
        return {k for k, _ in self.got}

    def wait(self, heard: Callable[[list[tuple[str, bytes]]], bool], timeout: float) -> bool:
        with self._cv:
            return self._cv.wait_for(lambda: heard(self._got), timeout)


@dataclass
class Run:
    endpoint: str
    creds: dict[Member, Credentials]
    router: zenoh.Session
    sessions: dict[Member, zenoh.Session]

    def __getitem__(self, member: Member) -> zenoh.Session:
        return self.sessions[member]


@pytest.fixture(scope="module")
def run(cfg: Config, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Run]:
    """A router with the run's dictionary and rules, and one client per member."""
    creds = new_credentials(MEMBERS)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    overrides = router_auth(creds, tmp_path_factory.mktemp("access"))
    overrides["access_control"] = acl(cfg, RUN, MEMBERS)
    router = open_session(zenoh_config(mode="router", endpoint=endpoint, overrides=overrides))
    sessions: dict[Member, zenoh.Session] = {}
    try:
        for m in MEMBERS:
            sessions[m] = open_session(zenoh_config(mode="client", endpoint=endpoint,
                                                    overrides=client_auth(creds[m])))
        yield Run(endpoint, creds, router, sessions)
    finally:
        for s in sessions.values():
            s.close()
        router.close()


@contextmanager
def listening(session: zenoh.Session, *key_exprs: str) -> Iterator[Inbox]:
    """One inbox for subscriptions declared in this order (the first declared first)."""
    inbox = Inbox()
    subs = [session.declare_subscriber(k, inbox.on_sample) for k in key_exprs]
    try:
        yield inbox
    finally:
        for sub in subs:
            sub.undeclare()


def put_until_heard(sender: zenoh.Session, key: str, *inboxes: Inbox) -> None:
    """Put fresh payloads on ``key`` until every inbox heard one of them."""
    sent: set[tuple[str, bytes]] = set()

    def heard(got: list[tuple[str, bytes]]) -> bool:
        return not sent.isdisjoint(got)

    deadline = time.monotonic() + TIMEOUT
    while time.monotonic() < deadline:
        payload = uuid.uuid4().bytes
        sent.add((key, payload))
        sender.put(key, payload, congestion_control=BLOCK)
        if all(inbox.wait(heard, 0.1) for inbox in inboxes):
            return
    pytest.fail(f"{key}: not heard within {TIMEOUT:g} s")


def assert_dropped(sender: zenoh.Session, forbidden: str, sentinel: str,
                   *inboxes: Inbox) -> bytes:
    """Put on ``forbidden`` between two sentinels on the same path: no inbox heard it.
    Returns the forbidden payload."""
    put_until_heard(sender, sentinel, *inboxes)  # every subscription is in place
    bad = b"forbidden " + uuid.uuid4().bytes
    sender.put(forbidden, bad, congestion_control=BLOCK)
    put_until_heard(sender, sentinel, *inboxes)  # heard after `bad` would have been
    for inbox in inboxes:
        assert (forbidden, bad) not in inbox.got
    return bad


@pytest.mark.parametrize("who", ["nobody", "wrong password", "another's password", "unknown"])
def test_only_the_runs_users_can_open_a_session(run: Run, who: str) -> None:
    agent2 = run.creds[("agent", 2)].password
    overrides: dict[str, Any] = {
        "nobody": {},
        "wrong password": client_auth(Credentials("agent-1", "wrong")),
        "another's password": client_auth(Credentials("agent-1", agent2)),
        "unknown": client_auth(Credentials("intruder-0", agent2)),
    }[who]
    with pytest.raises(SessionError):
        open_session(zenoh_config(mode="client", endpoint=run.endpoint, overrides=overrides))


def test_each_role_puts_what_it_owns_and_the_recorder_hears_it(run: Run) -> None:
    owned: list[tuple[Member, str]] = [
        (("agent", 1), keys.pose((0, 1), 1)),
        (("agent", 1), keys.cmd(1)),
        (("agent", 1), keys.status(1)),
        (("agent", 1), keys.event("agent", 1)),
        (("world", 0), keys.state(3)),
        (("world", 0), keys.clock),
        (("world", 0), keys.event("world", 0)),
        (("leader", 0), keys.ref(2)),
        (("leader", 0), keys.event("leader", 0)),
        (("recorder", 0), keys.event("recorder", 0)),
    ]
    with listening(run[("recorder", 0)], keys.everything) as recorder:
        for member, key in owned:
            put_until_heard(run[member], key, recorder)


def test_commands_and_poses_reach_their_receivers(run: Run) -> None:
    with (listening(run[("world", 0)], keys.cmd("*")) as world,
          listening(run[("agent", 2)], keys.pose_cell((0, 1))) as agent2_cell,
          listening(run[("agent", 3)], keys.all_poses) as agent3):
        put_until_heard(run[("agent", 1)], keys.cmd(1), world)
        put_until_heard(run[("agent", 2)], keys.cmd(2), world)
        put_until_heard(run[("agent", 1)], keys.pose((0, 1), 1), agent2_cell, agent3)


def test_a_publisher_declared_before_its_subscribers_still_delivers(run: Run) -> None:
    """As the roles do: publishers first, subscribers appear later. A client drops what it
    thinks nobody hears, so the rules must tell a publisher of the subscriptions on its keys
    (without that, measured: not one sample of a declared publisher arrived)."""
    pub = run[("agent", 3)].declare_publisher(keys.pose((2, 5), 3), congestion_control=BLOCK)
    try:
        with (listening(run[("agent", 1)], keys.pose_cell((2, 5))) as agent1,
              listening(run[("recorder", 0)], keys.everything) as recorder):
            deadline = time.monotonic() + TIMEOUT
            sent: set[tuple[str, bytes]] = set()
            while time.monotonic() < deadline:
                payload = uuid.uuid4().bytes
                sent.add((keys.pose((2, 5), 3), payload))
                pub.put(payload)
                if all(i.wait(lambda got: not sent.isdisjoint(got), 0.1)
                       for i in (agent1, recorder)):
                    break
            else:
                pytest.fail("a declared publisher's samples never arrived")
    finally:
        pub.undeclare()


def test_an_agent_cannot_command_another_robot(run: Run) -> None:
    with (listening(run[("world", 0)], keys.cmd("*")) as world,
          listening(run[("recorder", 0)], keys.everything) as recorder,
          listening(run.router, keys.everything) as router):
        assert_dropped(run[("agent", 1)], keys.cmd(2), keys.cmd(1), world, recorder, router)
        assert_dropped(run[("agent", 1)], keys.pose((0, 1), 2), keys.cmd(1), world, router)


def test_an_agent_cannot_put_the_clock(run: Run) -> None:
    with (listening(run[("world", 0)], keys.cmd("*")) as world,
          listening(run[("recorder", 0)], keys.everything) as recorder,
          listening(run[("leader", 0)], keys.clock) as leader):
        bad = assert_dropped(run[("agent", 1)], keys.clock, keys.cmd(1), world, recorder)
        # The world heard agent 1's sentinel: a clock it sends now follows the forbidden one.
        put_until_heard(run[("world", 0)], keys.clock, leader)
        assert (keys.clock, bad) not in leader.got


def test_the_leader_cannot_put_a_state(run: Run) -> None:
    with (listening(run[("agent", 1)], keys.state(1), keys.ref(1)) as agent1,
          listening(run[("recorder", 0)], keys.everything) as recorder):
        assert_dropped(run[("leader", 0)], keys.state(1), keys.ref(1), agent1, recorder)


def test_the_recorder_hears_all_but_cannot_put_the_clock(run: Run) -> None:
    with (listening(run.router, keys.everything) as router,
          listening(run[("leader", 0)], keys.clock) as leader):
        bad = assert_dropped(run[("recorder", 0)], keys.clock, keys.event("recorder", 0),
                             router)
        put_until_heard(run[("world", 0)], keys.clock, leader)
        assert (keys.clock, bad) not in leader.got


def test_an_agent_hears_its_own_state_only(run: Run) -> None:
    # The forbidden subscription first: once the allowed one is in place, so is it.
    with (listening(run[("agent", 1)], keys.state(2), keys.state(1)) as agent1,
          listening(run[("agent", 2)], keys.state(2)) as agent2):
        put_until_heard(run[("world", 0)], keys.state(2), agent2)  # it is routed to agent 2
        assert_dropped(run[("world", 0)], keys.state(2), keys.state(1), agent1)
        assert keys.state(2) not in agent1.heard_keys()


def test_an_agent_hears_its_own_leader_only(run: Run) -> None:
    with (listening(run[("agent", 1)], keys.ref(2), keys.ref(1)) as agent1,
          listening(run[("agent", 2)], keys.ref(2)) as agent2):
        put_until_heard(run[("leader", 0)], keys.ref(2), agent2)
        assert_dropped(run[("leader", 0)], keys.ref(2), keys.ref(1), agent1)
        assert keys.ref(2) not in agent1.heard_keys()


def test_the_world_sees_the_agents_tokens_and_no_forged_one(run: Run) -> None:
    def alive(token: str) -> Callable[[list[tuple[str, bytes]]], bool]:
        return lambda got: (token, b"alive") in got

    agent1, agent2, agent3 = (run[("agent", i)].liveliness() for i in (1, 2, 3))
    tokens = [agent2.declare_token(keys.alive("agent", 2)),
              agent3.declare_token(keys.alive("agent", 3))]
    world, recorder = Inbox(), Inbox()
    watches = [run[("world", 0)].liveliness().declare_subscriber(
                   keys.alive_all("agent"), world.on_token, history=True),
               run[("recorder", 0)].liveliness().declare_subscriber(
                   keys.alive_all(), recorder.on_token, history=True)]
    try:
        assert world.wait(alive(keys.alive("agent", 2)), TIMEOUT)
        assert world.wait(alive(keys.alive("agent", 3)), TIMEOUT)
        assert recorder.wait(alive(keys.alive("agent", 3)), TIMEOUT)
        # Agent 1 forges agent 7's token, then declares its own on the same path.
        tokens.append(agent1.declare_token(keys.alive("agent", 7)))
        own = agent1.declare_token(keys.alive("agent", 1))
        assert world.wait(alive(keys.alive("agent", 1)), TIMEOUT)
        assert keys.alive("agent", 7) not in world.heard_keys()
        own.undeclare()
        assert world.wait(lambda got: (keys.alive("agent", 1), b"gone") in got, TIMEOUT)
    finally:
        for watch in watches:
            watch.undeclare()
        for token in tokens:
            token.undeclare()
