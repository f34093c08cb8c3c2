"""A leader steered live from a ROS 2 Twist topic: its limit as mathematics, and the leader
role on an in-process bus (the test plays the world's clock) against a real Zenoh router
process and a teleop node process (zenoh-ros2-sdk, not our wire): it follows the Twist,
within the wheels' share, and stops when the teleop process dies."""

from __future__ import annotations

import argparse
import copy
import math
import sys
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest

from bus.role import Role
from bus.session import free_port
from bus.testing import LoopbackBus
from leader.leader import run_leader
from swarm.config.model import Config, ConfigError, parse_config
from swarm.law.kinematics import arc
from swarm.law.paths import within_share
from swarm.wire import codec
from swarm.wire.keys import Keys
from swarm.wire.messages import LeaderRef, WorldClock

from .standins import started

KEYS = Keys("steer")
TOPIC = "/teleop/cmd_vel"


def test_within_share_keeps_the_curvature_and_the_wheels_under_the_cap() -> None:
    r, L, cap = 3.5, 16.0, 10.0
    assert within_share(10.0, 0.2, r, L, cap) == (10.0, 0.2)  # 3.31 rad/s: as it is
    u, w = within_share(200.0, 0.2, r, L, cap)
    assert (abs(u) + abs(w) * L / 2) / r == pytest.approx(cap)
    assert u / w == pytest.approx(200.0 / 0.2)
    assert within_share(-200.0, -3.0, r, L, cap)[0] < 0
    assert within_share(math.nan, 0.1, r, L, cap) == (0.0, 0.0)
    assert within_share(1.0, math.inf, r, L, cap) == (0.0, 0.0)


def _config(paper: dict[str, Any], port: int, mode: str = "realtime") -> Config:
    data = copy.deepcopy(paper)
    data["run"] = {**data["run"], "mode": mode, "duration": 600.0}
    data["ros2"] = {"connect": [f"tcp/127.0.0.1:{port}"]}
    data["leaders"] = [{"id": 1, "start": [0.0, 0.0, 0.0], "follower": 1,
                        "steer": {"topic": TOPIC}}]
    return parse_config(data)


def test_a_steered_leader_is_refused_in_lockstep(paper_dict: dict[str, Any]) -> None:
    with pytest.raises(ConfigError) as err:
        _config(paper_dict, 7447, mode="lockstep")
    assert err.value.problems == [
        'leaders[0].steer: a steered leader needs run.mode = "realtime" (its references come '
        "from a person at run time: lockstep and swarm sim cannot reproduce them)"]


class _Clock:
    """Plays the world: one WorldClock per call, answered by the leader's LeaderRef."""

    def __init__(self, bus: LoopbackBus) -> None:
        self.bus, self.k, self.seen = bus, 0, 0
        self.refs: list[LeaderRef] = []

    def tick(self) -> LeaderRef:
        self.bus.put(KEYS.clock, codec.encode(WorldClock(tick=self.k, t=self.k * 0.01,
                                                          live=[1, 2, 3])))
        self.seen, payload = self.bus.expect(KEYS.ref(1), after=self.seen)
        self.seen += 1
        self.k += 1
        self.refs.append(codec.decode(LeaderRef, payload, "ref"))
        return self.refs[-1]

    def until(self, want: Any, timeout: float = 60.0) -> Iterator[LeaderRef]:
        """Ticks until ``want(ref)``; the references on the way."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            ref = self.tick()
            if want(ref):
                return
            yield ref
        raise AssertionError(f"no such reference within {timeout} s: last {self.refs[-1]}")


def test_the_leader_follows_the_teleop_within_limits_and_stops_when_it_goes(
        paper_dict: dict[str, Any]) -> None:
    port = free_port()
    router = started([sys.executable, "-m", "tests.fleet.router", f"tcp/127.0.0.1:{port}"],
                      "router:")
    teleop = None
    bus = LoopbackBus()
    cfg = _config(paper_dict, port)
    role = Role("leader", 0, cfg, KEYS, bus.link("leader"))
    thread = threading.Thread(target=run_leader, args=(role, argparse.Namespace()))
    try:
        thread.start()
        assert role.link.await_tokens(KEYS.alive("leader", 0), bool, 30.0)
        clock = _Clock(bus)
        assert clock.tick().u == 0.0  # no publisher yet: standing
        teleop = started([sys.executable, "-m", "tests.leader.teleop", str(port), TOPIC],
                          "teleop: up")
        assert teleop.stdin is not None
        teleop.stdin.write("0.1 0.2\n")  # 0.1 m/s = 10 cm/s, 0.2 rad/s: within the share
        teleop.stdin.flush()
        list(clock.until(lambda r: (r.u, r.omega) == (10.0, 0.2)))
        teleop.stdin.write("2.0 0.2\n")  # 200 cm/s: beyond; scaled to half the wheel limit
        teleop.stdin.flush()
        list(clock.until(lambda r: r.u > 10.0))
        ref = clock.tick()
        m = cfg.robot
        assert (ref.u + ref.omega * m.axle_length / 2) / m.wheel_radius == pytest.approx(
            0.5 * m.max_wheel_speed)
        assert ref.u / ref.omega == pytest.approx(200.0 / 0.2)
        teleop.kill()  # the publisher goes: its session, and its graph token, with it
        teleop.wait(10)
        list(clock.until(lambda r: (r.u, r.omega) == (0.0, 0.0)))
        for _ in range(5):  # and stays at rest
            assert (clock.tick().u, clock.refs[-1].omega) == (0.0, 0.0)
        # Every pose is the arc of the previous reference's (u, ω): eq. (1), exactly.
        for a, b in zip(clock.refs, clock.refs[1:], strict=False):
            assert (b.x, b.y, b.theta) == arc(a.x, a.y, a.theta, a.u, a.omega, cfg.run.dt)
        assert max(r.y for r in clock.refs) > 0  # it went somewhere along its heading
    finally:
        role.stopping.set()
        thread.join(10.0)
        role.close()
        for proc in (teleop, router):
            if proc is not None and proc.poll() is None:
                proc.terminate()
                proc.wait(10)
