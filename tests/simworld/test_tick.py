"""The world's tick protocol around a fake plant, on an in-process bus (bus.testing).

The test plays the agents (it answers each RobotState with a WheelCommand from the bus
callback) and the plant records what it was told; so what is checked is the protocol itself:
one state per live robot per tick, the commands of tick k applied between k and k+1, a lost
or silent robot held still, the final clock last.
"""

from __future__ import annotations

import argparse
import copy
import threading
from pathlib import Path
from typing import Any

import msgspec
import numpy as np
import zenoh
from numpy.typing import NDArray

from bus.access import acl, username
from bus.role import Role
from bus.testing import LoopbackBus
from simworld.world import run_clock
from swarm.config.model import Config, parse_config
from swarm.law.wheels import wheels_to_unicycle
from swarm.sim.trajectory import Trajectory
from swarm.wire import codec
from swarm.wire.keys import Keys
from swarm.wire.messages import Event, EventKind, RobotState, WheelCommand, WorldClock

KEYS = Keys("t")


class FakePlant:
    """Robot i moves +x by its left wheel speed each step; keeps every wheels array."""

    def __init__(self, n: int) -> None:
        self._poses = np.zeros((n, 3))
        self.applied: list[NDArray[np.float64]] = []

    def poses(self) -> NDArray[np.float64]:
        return self._poses

    def step(self, wheels: NDArray[np.float64]) -> None:
        self.applied.append(wheels.copy())
        self._poses = self._poses + np.column_stack([wheels[:, 0], np.zeros((len(wheels), 2))])


def _config(paper_dict: dict[str, Any], deadline: float = 5.0, max_missed: int = 3) -> Config:
    data = copy.deepcopy(paper_dict)
    data["robots"] = [{"id": 1, "start": [0.0, 0.0, 0.0]}, {"id": 2, "start": [100.0, 0.0, 0.0]}]
    data["leaders"] = []
    data["run"] = {**data["run"], "duration": 0.06}  # 6 ticks
    data["lockstep"] = {"deadline": deadline, "max_missed": max_missed}
    return parse_config(data)


class _World:
    """run_clock on a fake plant, in a thread from :meth:`finish`; ``answer(state)`` plays
    the agents."""

    def __init__(self, cfg: Config, answer: Any, trajectory: Path | None = None) -> None:
        self.bus = LoopbackBus()
        self.plant = FakePlant(len(cfg.robot_ids))
        agents = self.bus.link("agents")
        self.tokens = {i: agents.declare_token(KEYS.alive("agent", i)) for i in cfg.robot_ids}

        def on_state(key: str, payload: bytes) -> None:
            cmd = answer(codec.decode(RobotState, payload, key))
            if cmd is not None:
                self.bus.put(KEYS.cmd(cmd.id), codec.encode(cmd))

        agents.subscribe(KEYS.state("*"), on_state)
        link = self.bus.link("world")
        self.subscribed: list[str] = []  # every key the world subscribes to
        declare = link.subscribe

        def subscribe(key: str, on_bytes: Any) -> Any:
            self.subscribed.append(key)
            return declare(key, on_bytes)

        link.subscribe = subscribe  # type: ignore[method-assign]
        role = Role("world", 0, cfg, KEYS, link)
        args = argparse.Namespace(await_members=[], startup_timeout=10.0,
                                  trajectory=trajectory, set=[])
        self.code: list[int] = []
        self.thread = threading.Thread(
            target=lambda: self.code.append(run_clock(role, args, self.plant)))

    def finish(self) -> list[tuple[str, bytes]]:
        """Start the world and wait for it to end the run."""
        self.thread.start()
        self.thread.join(30.0)
        assert self.code == [0]
        return self.bus.puts

    def of(self, key: str, model: type[Any]) -> list[Any]:
        return [codec.decode(model, p, k) for k, p in self.bus.puts if k == key]


def _cmd(st: RobotState, w: float) -> WheelCommand:
    return WheelCommand(id=st.id, tick=st.tick, t=st.t, w_left=w, w_right=w, u=0.0, omega=0.0,
                        theta_d=0.0, neighbours=[])


def test_commands_of_tick_k_drive_the_plant_from_k_to_k_plus_1(paper_dict: dict[str, Any]):
    cfg = _config(paper_dict)
    world = _World(cfg, lambda st: _cmd(st, 10 * st.id + st.tick))
    world.finish()
    steps = cfg.steps
    assert [w.tolist() for w in world.plant.applied] == [
        [[10 + k, 10 + k], [20 + k, 20 + k]] for k in range(steps)]
    clocks = world.of(KEYS.clock, WorldClock)
    assert [c.tick for c in clocks] == [*range(steps + 1), steps]
    assert [c.final for c in clocks] == [False] * (steps + 1) + [True]
    # Each robot hears its own pose, every tick, as the plant had it.
    xs = [s.x for s in world.of(KEYS.state(2), RobotState)]
    assert xs == [0.0 + sum(20 + j for j in range(k)) for k in range(steps + 1)]


def test_a_run_nothing_records_is_kept_by_the_clock(paper_dict: dict[str, Any],
                                                   tmp_path: Path):
    cfg = _config(paper_dict)
    world = _World(cfg, lambda st: _cmd(st, 10 * st.id + st.tick), tmp_path / "t.npz")
    world.finish()
    traj = Trajectory.load(tmp_path / "t.npz")
    states = {i: world.of(KEYS.state(i), RobotState) for i in cfg.robot_ids}
    assert traj.robot_ids.tolist() == cfg.robot_ids
    assert len(traj.t) == cfg.steps + 1
    for col, i in enumerate(cfg.robot_ids):  # every state it published, as published
        assert traj.poses[:, col].tolist() == [[s.x, s.y, s.theta] for s in states[i]]
    # The commands it took: wheel speeds (saturated) -> (u, ω) of eq. (2), tick by tick.
    wl = np.array([[10.0 * i + k for i in cfg.robot_ids] for k in range(cfg.steps)])
    sl = sr = np.clip(wl, -cfg.robot.max_wheel_speed, cfg.robot.max_wheel_speed)
    u, omega = wheels_to_unicycle(sl, sr, cfg.robot.wheel_radius, cfg.robot.axle_length)
    assert np.array_equal(traj.u, u) and np.array_equal(traj.omega, omega)


def test_the_world_subscribes_only_to_keys_its_access_rules_grant(paper_dict: dict[str, Any],
                                                                  tmp_path: Path):
    """A router under the run's access rules drops a subscription no granted key includes
    (checked against zenoh 1.10: ``leader/*/ref`` hears nothing where ``leader/1/ref`` is
    granted), so the world keeping a run must subscribe to each leader's key, not a wildcard."""
    data = copy.deepcopy(paper_dict)
    data["robots"] = [{"id": 1, "start": [0.0, 0.0, 0.0]}, {"id": 2, "start": [100.0, 0.0, 0.0]}]
    data["run"] = {**data["run"], "duration": 0.03}
    cfg = parse_config(data)
    assert cfg.leaders, "the check needs a leader's reference to be heard"
    world = _World(cfg, lambda st: _cmd(st, 0.0), tmp_path / "t.npz")
    world.finish()
    rules = acl(cfg, KEYS.run_id, [("world", 0)])["rules"]
    granted = [zenoh.KeyExpr(k) for r in rules if r["id"] == f"{username('world', 0)}:subscribe"
               for k in r["key_exprs"]]
    assert any("leader" in k for k in world.subscribed)
    for key in world.subscribed:
        assert any(g.includes(zenoh.KeyExpr(key)) for g in granted), key


def test_a_silent_robot_misses_its_deadline_and_stands_still(paper_dict: dict[str, Any]):
    cfg = _config(paper_dict, deadline=0.1)
    world = _World(cfg, lambda st: None if (st.id, st.tick) == (2, 2) else _cmd(st, 1.0))
    world.finish()
    assert world.plant.applied[2].tolist() == [[1.0, 1.0], [0.0, 0.0]]
    assert world.plant.applied[3].tolist() == [[1.0, 1.0], [1.0, 1.0]]
    missed = [e for e in world.of(KEYS.event("world", 0), Event)
              if e.kind is EventKind.MISSED_DEADLINE]
    assert [(e.tick, e.peer) for e in missed] == [(2, 2)]


def test_a_hung_robot_is_given_up_after_max_missed_and_taken_back_when_it_speaks(
        paper_dict: dict[str, Any]):
    cfg = _config(paper_dict, deadline=0.1, max_missed=2)
    world = _World(cfg, lambda st: None if st.id == 2 and 1 <= st.tick <= 3 else _cmd(st, 1.0))
    world.finish()
    assert [w[1].tolist() for w in world.plant.applied] == (
        [[1.0, 1.0]] + [[0.0, 0.0]] * 3 + [[1.0, 1.0]] * 2)
    events = [(e.kind, e.tick) for e in world.of(KEYS.event("world", 0), Event)
              if e.peer == 2]
    assert events == [(EventKind.MISSED_DEADLINE, 1), (EventKind.MISSED_DEADLINE, 2),
                      (EventKind.UNRESPONSIVE, 2), (EventKind.RESPONSIVE, 4)]


def test_a_lost_robot_is_stopped_and_no_longer_served(paper_dict: dict[str, Any]):
    cfg = _config(paper_dict)
    holder: list[_World] = []

    def answer(st: RobotState) -> WheelCommand | None:
        if (st.id, st.tick) == (2, 3):
            holder[0].tokens[2].undeclare()  # agent 2 dies instead of answering
            return None
        return _cmd(st, 1.0)

    world = _World(cfg, answer)
    holder.append(world)
    world.finish()
    assert [w[1].tolist() for w in world.plant.applied] == [[1.0, 1.0]] * 3 + [[0.0, 0.0]] * 3
    assert [s.tick for s in world.of(KEYS.state(2), RobotState)] == [0, 1, 2, 3]
    lost = [e for e in world.of(KEYS.event("world", 0), Event) if e.kind is EventKind.ROBOT_LOST]
    assert [(e.tick, e.peer) for e in lost] == [(3, 2)]
    assert world.of(KEYS.clock, WorldClock)[-1].live == [1]


def test_a_robot_whose_agent_comes_back_rejoins_at_the_next_tick(paper_dict: dict[str, Any]):
    cfg = _config(paper_dict)
    holder: list[_World] = []

    def answer(st: RobotState) -> WheelCommand | None:
        world = holder[0]
        if (st.id, st.tick) == (2, 2):
            world.tokens[2].undeclare()  # agent 2 dies...
            return None
        if (st.id, st.tick) == (1, 3):  # ... and is restarted during tick 3
            world.tokens[2] = world.bus.link("agent-2").declare_token(KEYS.alive("agent", 2))
        return _cmd(st, 1.0)

    world = _World(cfg, answer)
    holder.append(world)
    world.finish()
    assert [s.tick for s in world.of(KEYS.state(2), RobotState)] == [0, 1, 2, 4, 5, 6]
    assert [w[1].tolist() for w in world.plant.applied] == (
        [[1.0, 1.0]] * 2 + [[0.0, 0.0]] * 2 + [[1.0, 1.0]] * 2)
    events = [(e.kind, e.tick) for e in world.of(KEYS.event("world", 0), Event) if e.peer == 2]
    assert events == [(EventKind.ROBOT_LOST, 2), (EventKind.ROBOT_REJOINED, 4)]
    assert world.of(KEYS.clock, WorldClock)[-1].live == [1, 2]


def test_bad_commands_are_refused_and_reported(paper_dict: dict[str, Any]):
    cfg = _config(paper_dict)
    sent: list[int] = []

    def answer(st: RobotState) -> WheelCommand | None:
        if st.tick == 1 and not sent:
            sent.append(1)
            world_bus.put(KEYS.cmd(1), b"{not json")
            spoof = msgspec.structs.replace(_cmd(st, 99.0), id=2)
            world_bus.put(KEYS.cmd(1), codec.encode(spoof))  # robot 2's command on 1's key
        return _cmd(st, 1.0)

    world = _World(cfg, answer)
    world_bus = world.bus
    world.finish()
    assert all((w == 1.0).all() for w in world.plant.applied)  # the spoof drove nothing
    bad = [e.detail for e in world.of(KEYS.event("world", 0), Event)
           if e.kind is EventKind.MALFORMED]
    assert len(bad) == 2 and "not a WheelCommand" in bad[0]
    assert "WheelCommand of id 2 on the key of id 1" in bad[1]


def test_a_robot_entering_an_obstacle_is_an_event_once_per_entry(paper_dict: dict[str, Any]):
    """Robot 1 moves +10 per tick through x = 0, 10, ..., 60: inside the disc around 25
    (radius 6) at x = 20 and 30 (one entry, at tick 2), inside the one around 50 at tick 5."""
    data = copy.deepcopy(paper_dict)
    data["robots"] = [{"id": 1, "start": [0.0, 0.0, 0.0]}, {"id": 2, "start": [100.0, 0.0, 0.0]}]
    data["leaders"] = []
    data["run"] = {**data["run"], "duration": 0.06}
    data["obstacles"] = [{"center": [25.0, 0.0], "radius": 6.0},
                         {"center": [50.0, 0.0], "radius": 1.0}]
    world = _World(parse_config(data), lambda st: _cmd(st, 10.0 if st.id == 1 else 0.0))
    world.finish()
    events = [e for e in world.of(KEYS.event("world", 0), Event)
              if e.kind is EventKind.OBSTACLE_CONTACT]
    assert [(e.tick, e.peer, e.detail) for e in events] == [
        (2, 1, "its centre is inside obstacles[0]"), (5, 1, "its centre is inside obstacles[1]")]
