"""A run across hosts: Linux network namespaces made by the test stand in for the hosts.

hub (`swarm router`), base (world, leader, recorder) and two robot hosts, joined by veth pairs
on a bridge in the hub, with addresses only inside those namespaces. Members prove they belong
to the run by passwords (`swarm secrets`) or by mutual TLS with the run's own CA (`swarm
certs`); the router applies the run's access rules. In lockstep the trajectory the base host
writes is the single-process simulation's, bit for bit.
"""

from __future__ import annotations

import os
import secrets
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from swarm.config import load_config
from swarm.sim import simulate
from swarm.trajectory import Trajectory

from .conftest import CONFIGS, ROOT, variant

SWARM = [sys.executable, "-m", "launcher.cli"]
HOSTS = ("hub", "base", "robots1", "robots2")


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


class Net:
    """The namespaces, and the hub's address on their bridge."""

    def __init__(self) -> None:
        tag = secrets.token_hex(3)
        self.ns = {h: f"sw{tag}{h}" for h in HOSTS}
        net = f"10.{int(tag[:2], 16) % 200 + 20}.{int(tag[2:4], 16)}"
        self.addr = {h: f"{net}.{k + 1}" for k, h in enumerate(HOSTS)}
        hub = self.ns["hub"]
        for ns in self.ns.values():
            _ip("netns", "add", ns)
            _ip("-n", ns, "link", "set", "lo", "up")
        _ip("-n", hub, "link", "add", "br0", "type", "bridge")
        _ip("-n", hub, "addr", "add", f"{self.addr['hub']}/24", "dev", "br0")
        _ip("-n", hub, "link", "set", "br0", "up")
        for k, h in enumerate(HOSTS[1:]):
            a, b = f"sw{tag}v{k}", f"sw{tag}b{k}"
            _ip("link", "add", a, "type", "veth", "peer", "name", b)
            _ip("link", "set", a, "netns", self.ns[h])
            _ip("link", "set", b, "netns", hub)
            _ip("-n", hub, "link", "set", b, "master", "br0", "up")
            _ip("-n", self.ns[h], "addr", "add", f"{self.addr[h]}/24", "dev", a)
            _ip("-n", self.ns[h], "link", "set", a, "up")

    def run(self, host: str, args: list[str], log: Path) -> subprocess.Popen[bytes]:
        return subprocess.Popen(["ip", "netns", "exec", self.ns[host], *SWARM, *args],
                                stdout=log.open("wb"), stderr=subprocess.STDOUT, cwd=ROOT)

    def close(self) -> None:
        for ns in self.ns.values():
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


@pytest.fixture
def net() -> Iterator[Net]:
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("network namespaces need root and iproute2")
    try:
        made = Net()
    except subprocess.CalledProcessError as err:
        pytest.skip(f"cannot make network namespaces here: {err.stderr.strip()}")
    yield made
    made.close()


@pytest.mark.parametrize(("name", "duration", "robots", "auth"), [
    ("two_leaders.toml", 10.0, ("agent:1", "agent:2-3"), "certs"),
    ("swarm12.toml", 5.0, ("agent:1-6", "agent:7-12"), "certs"),
    ("two_leaders.toml", 5.0, ("agent:1", "agent:2-3"), "secrets"),
])
def test_a_run_across_four_hosts_equals_the_single_process_sim(
        net: Net, tmp_path: Path, name: str, duration: float, robots: tuple[str, str],
        auth: str):
    cfg_path = variant(CONFIGS / name, tmp_path / name, run={"duration": duration})
    run_id = f"mh{secrets.token_hex(3)}"
    made = [*SWARM, auth, str(cfg_path), "--run-id", run_id, "-o", str(tmp_path / auth)]
    scheme = "tcp"
    if auth == "certs":
        made += ["--host", net.addr["hub"]]
        scheme = "tls"
    subprocess.run(made, check=True, capture_output=True, cwd=ROOT)
    endpoint = f"{scheme}/{net.addr['hub']}:7447"
    common = ["--run-id", run_id, f"--{auth}", str(tmp_path / auth)]
    router = subprocess.Popen(["ip", "netns", "exec", net.ns["hub"], *SWARM, "router",
                               str(cfg_path), "--listen", endpoint, *common],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                              cwd=ROOT)
    procs = {}
    try:
        assert router.stdout is not None
        ready = router.stdout.readline()  # printed once the router listens
        assert ready.startswith(f"router: run {run_id} on {endpoint}"), ready
        for host, roles in (("robots1", robots[0]), ("robots2", robots[1]),
                            ("base", "world,leader,recorder")):
            procs[host] = net.run(host, ["up", str(cfg_path), "--roles", roles, "--connect",
                                         endpoint, *common, "--out", str(tmp_path / host),
                                         "--no-progress"], tmp_path / f"{host}.log")
        codes = {h: p.wait(timeout=300) for h, p in procs.items()}
    finally:
        for p in [*procs.values(), router]:
            if p.poll() is None:
                p.terminate()
                p.wait(timeout=30)
    logs = {h: (tmp_path / f"{h}.log").read_text() for h in procs}
    assert codes == {"robots1": 0, "robots2": 0, "base": 0}, logs
    assert "settled into the band" in logs["base"]
    traj = Trajectory.load(tmp_path / "base" / "trajectory.npz")
    ref = simulate(load_config(cfg_path))
    np.testing.assert_array_equal(traj.poses, ref.poses)
    np.testing.assert_array_equal(traj.leaders, ref.leaders)
