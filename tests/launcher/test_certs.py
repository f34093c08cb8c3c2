"""`swarm certs`: mutual TLS with the run's own CA, and access rules by certificate name."""

from __future__ import annotations

import stat
import threading
import time
from pathlib import Path

import pytest
import zenoh

from bus.access import tls_client
from bus.session import SessionError, free_port, open_session, zenoh_config
from launcher.certs import write_certs
from launcher.registry import ROLES
from launcher.secrets import members, plan_of, router_overrides
from swarm.config.model import load_config
from swarm.wire.keys import Keys

from ..conftest import CONFIGS

CONFIG = CONFIGS / "two_leaders.toml"
RUN = "tls-test"
keys = Keys(RUN)


def test_only_certificates_of_the_runs_ca_connect_and_rules_follow_the_name(tmp_path: Path):
    cfg = load_config(CONFIG)
    plan = plan_of(cfg, ROLES)
    write_certs(members(plan), ["127.0.0.1"], tmp_path / "run", RUN)
    write_certs(members(plan), ["127.0.0.1"], tmp_path / "other", "other")
    for key in (tmp_path / "run").glob("*.key"):
        assert stat.S_IMODE(key.stat().st_mode) == 0o600
    endpoint = f"tls/127.0.0.1:{free_port()}"
    router = open_session(zenoh_config(mode="router", endpoint=endpoint, overrides=router_overrides(
        cfg, RUN, plan, certs=tmp_path / "run")))
    try:
        with pytest.raises(SessionError):  # a certificate of another run's CA
            open_session(zenoh_config(mode="client", endpoint=endpoint,
                                      overrides=tls_client(tmp_path / "other", ("agent", 1))))
        with pytest.raises(SessionError):  # no certificate at all
            open_session(zenoh_config(mode="client", endpoint=endpoint, overrides={
                "transport/link/tls/root_ca_certificate": str(tmp_path / "run" / "ca.pem")}))
        world = open_session(zenoh_config(mode="client", endpoint=endpoint,
                                          overrides=tls_client(tmp_path / "run", ("world", 0))))
        agent = open_session(zenoh_config(mode="client", endpoint=endpoint,
                                          overrides=tls_client(tmp_path / "run", ("agent", 1))))
        heard: set[str] = set()
        own = threading.Event()

        def on_cmd(sample: zenoh.Sample) -> None:
            heard.add(str(sample.key_expr))
            if str(sample.key_expr) == keys.cmd(1):
                own.set()

        sub = world.declare_subscriber(keys.cmd("*"), on_cmd)
        deadline = time.monotonic() + 10.0
        while not own.is_set() and time.monotonic() < deadline:
            agent.put(keys.cmd(2), b"forged", congestion_control=zenoh.CongestionControl.BLOCK)
            agent.put(keys.cmd(1), b"mine", congestion_control=zenoh.CongestionControl.BLOCK)
            own.wait(0.1)
        assert own.is_set(), "agent 1's own command never reached the world"
        assert heard == {keys.cmd(1)}  # robot 2's command, from agent 1's certificate: dropped
        sub.undeclare()
        agent.close()
        world.close()
    finally:
        router.close()
