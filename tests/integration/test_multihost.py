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
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from swarm.config.model import load_config
from swarm.sim.run import simulate
from swarm.sim.trajectory import Trajectory

from ..conftest import CONFIGS, ROOT, SWARM
from .conftest import variant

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
        self.copies: list[threading.Thread] = []
        """The threads copying each process's output to its log."""
        self.link: dict[str, str] = {}
        """Each host's end of its veth pair."""
        for k, h in enumerate(HOSTS[1:]):
            a, b = f"sw{tag}v{k}", f"sw{tag}b{k}"
            self.link[h] = a
            _ip("link", "add", a, "type", "veth", "peer", "name", b)
            _ip("link", "set", a, "netns", self.ns[h])
            _ip("link", "set", b, "netns", hub)
            _ip("-n", hub, "link", "set", b, "master", "br0", "up")
            _ip("-n", self.ns[h], "addr", "add", f"{self.addr[h]}/24", "dev", a)
            _ip("-n", self.ns[h], "link", "set", a, "up")

    def run(self, host: str, args: list[str], log: Path,
            on_line: Callable[[str], None] | None = None) -> subprocess.Popen[str]:
        """``swarm ARGS`` on ``host``, its output copied to ``log`` line by line."""
        proc = subprocess.Popen(["ip", "netns", "exec", self.ns[host], *SWARM, *args],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                cwd=ROOT)

        def copy() -> None:
            assert proc.stdout is not None
            with log.open("w") as f:
                for line in proc.stdout:
                    f.write(line)
                    f.flush()
                    if on_line is not None:
                        on_line(line)

        thread = threading.Thread(target=copy, daemon=True)
        thread.start()
        self.copies.append(thread)
        return proc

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
    logs = _run_across(net, tmp_path, cfg_path, robots, auth)
    assert "settled into the band" in logs["base"]
    traj = Trajectory.load(tmp_path / "base" / "trajectory.npz")
    ref = simulate(load_config(cfg_path))
    np.testing.assert_array_equal(traj.poses, ref.poses)
    np.testing.assert_array_equal(traj.leaders, ref.leaders)


def test_a_robot_host_cut_off_for_3_s_stops_its_robots_and_they_come_back(
        net: Net, tmp_path: Path):
    """realtime: robots2's link goes down for 3 s (ip link set down/up). Its robots stop
    within cmd_timeout (the world gets no commands), robot 1 goes on; after the heal the
    commands flow again and the formation is back in its band."""
    cfg_path = variant(CONFIGS / "two_leaders.toml", tmp_path / "p.toml",
                       run={"duration": 14.0, "mode": "realtime"})
    cut = (3.0, 6.0)  # wall seconds after every role is live (realtime: 1 sim s per wall s)

    def partition(live: float) -> None:
        until = live + cut[0]
        time.sleep(max(0.0, until - time.monotonic()))  # a fault at a wall time, realtime
        _ip("-n", net.ns["robots2"], "link", "set", net.link["robots2"], "down")
        time.sleep(cut[1] - cut[0])  # the outage itself lasts 3 wall seconds
        _ip("-n", net.ns["robots2"], "link", "set", net.link["robots2"], "up")

    logs = _run_across(net, tmp_path, cfg_path, ("agent:1", "agent:2-3"), "certs",
                       during=partition)
    assert "stale_command" in logs["base"], logs["base"]
    cfg = load_config(cfg_path)
    traj = Trajectory.load(tmp_path / "base" / "trajectory.npz")
    dt, rt = cfg.run.dt, cfg.realtime
    moving = np.any(traj.poses[1:] != traj.poses[:-1], axis=-1)  # (K, N)
    still = np.nonzero(~moving[:, 1] & ~moving[:, 2])[0] * dt  # robots 2 and 3 both still
    stopped = still[still > 1.0]
    assert stopped.size, "robots 2 and 3 never stopped"
    outage = stopped[-1] - stopped[0]
    assert 3.0 - 2 * rt.cmd_timeout <= outage <= 3.0 + 1.5, outage
    k0, k1 = round(stopped[0] / dt), round(stopped[-1] / dt)
    assert moving[k0:k1, 0].mean() > 0.9  # robot 1, on another host, went on
    assert moving[k1 + 1:, 1:].all(axis=0).any()  # and they moved again after the heal
    d = np.linalg.norm(traj.poses[:, :, None, :2] - traj.poses[:, None, :, :2], axis=-1)
    pairs = d[:, [0, 0, 1], [1, 2, 2]]
    in_band = np.all(np.abs(pairs - cfg.potential.r_d) <= cfg.potential.band, axis=1)
    back = np.nonzero(in_band[k1:])[0]
    assert back.size, "the formation never came back into its band"
    recovery = back[0] * dt
    print(f"formation back in its band {recovery:.2f} s after the heal")
    assert recovery <= 5.0


def _run_across(net: Net, tmp_path: Path, cfg_path: Path, robots: tuple[str, str], auth: str,
                during: Callable[[float], None] | None = None) -> dict[str, str]:
    """Router on hub, the robots on robots1 and robots2, the rest on base; all exit 0.
    ``during(t_live)`` runs once the base host has printed that every role is live."""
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
    procs: dict[str, subprocess.Popen[str]] = {}
    live = threading.Event()

    def watch(line: str) -> None:
        if "roles live" in line:
            live.set()

    try:
        assert router.stdout is not None
        ready = router.stdout.readline()  # printed once the router listens
        assert ready.startswith(f"router: run {run_id} on {endpoint}"), ready
        for host, roles in (("robots1", robots[0]), ("robots2", robots[1]),
                            ("base", "world,leader,recorder")):
            procs[host] = net.run(host, ["up", str(cfg_path), "--roles", roles, "--connect",
                                         endpoint, *common, "--out", str(tmp_path / host),
                                         "--no-progress"], tmp_path / f"{host}.log",
                                  on_line=None if host != "base" else watch)
        if during is not None:
            assert live.wait(120), "the run never became live"
            during(time.monotonic())
        codes = {h: p.wait(timeout=300) for h, p in procs.items()}
    finally:
        for p in [*procs.values(), router]:
            if p.poll() is None:
                p.terminate()
                p.wait(timeout=30)
    for thread in net.copies:
        thread.join(30)  # each ends at its process's end of output
    logs = {h: (tmp_path / f"{h}.log").read_text() for h in procs}
    assert codes == {"robots1": 0, "robots2": 0, "base": 0}, logs
    return logs
