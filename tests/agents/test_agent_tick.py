"""The agent's per-tick logic on an in-process bus (bus.testing): no Zenoh session, no process.

The test plays the world, the peers and the leader; the agent is the real role loop on a real
Role, so decoding, key/id validation and malformed reports are exercised as in a run.
"""

from __future__ import annotations

import argparse
import copy
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from agents.agent import run_agent
from bus.role import Role
from bus.testing import LoopbackBus
from swarm.config.model import Config, parse_config
from swarm.law.control import Reference, control_step
from swarm.law.controller import load_controller
from swarm.law.params import LawParams
from swarm.wire import codec
from swarm.wire.cells import cell_of, cell_size
from swarm.wire.keys import Keys
from swarm.wire.messages import (
    AgentStatus,
    Event,
    EventKind,
    LeaderRef,
    Pose,
    RobotState,
    WheelCommand,
)

KEYS = Keys("t")


def _config(paper_dict: dict[str, Any], *, leader: bool = False, deadline: float = 5.0,
            duration: float | None = None) -> Config:
    """Robot 1 at the origin, robot 2 within R_s, robot 3 far beyond it."""
    data = copy.deepcopy(paper_dict)
    if duration is not None:
        data["run"]["duration"] = duration
    data["robots"] = [{"id": 1, "start": [0.0, 0.0, 0.0]}, {"id": 2, "start": [100.0, 0.0, 0.0]},
                      {"id": 3, "start": [5000.0, 0.0, 0.0]}]
    data["leaders"] = data["leaders"] if leader else []
    data["lockstep"] = {"deadline": deadline}
    return parse_config(data)


class _Run:
    """Agent 1's loop in a thread, on a fresh bus."""

    def __init__(self, cfg: Config) -> None:
        self.cfg, self.bus = cfg, LoopbackBus()
        self.role = Role("agent", 1, cfg, KEYS, self.bus.link("agent-1"))
        self.cell = cell_size(cfg.potential.R_s, cfg.robot.max_speed, cfg.run.dt)
        self.thread = threading.Thread(target=run_agent, args=(self.role, argparse.Namespace()))
        self.thread.start()
        assert self.role.link.await_tokens(KEYS.alive("agent", 1), bool, 10.0)

    def put(self, key: str, msg: Any) -> None:
        self.bus.put(key, codec.encode(msg))

    def state(self, tick: int, x: float, y: float, th: float) -> RobotState:
        st = RobotState(id=1, tick=tick, t=tick * self.cfg.run.dt, x=x, y=y, theta=th)
        self.put(KEYS.state(1), st)
        return st

    def pose(self, rid: int, tick: int, x: float, y: float) -> None:
        self.put(KEYS.pose(cell_of(x, y, self.cell), rid),
                 Pose(id=rid, tick=tick, t=tick * self.cfg.run.dt, x=x, y=y, theta=0.0))

    def cmd(self, after: int = 0) -> tuple[int, WheelCommand]:
        n, payload = self.bus.expect(KEYS.cmd(1), after=after)
        return n, codec.decode(WheelCommand, payload, "cmd")

    def events(self) -> list[Event]:
        return [codec.decode(Event, p, k) for k, p in self.bus.puts
                if k == KEYS.event("agent", 1)]

    def stop(self) -> None:
        self.role.stopping.set()
        self.thread.join(10.0)
        assert not self.thread.is_alive()


@pytest.fixture
def runs() -> Iterator[list[_Run]]:
    started: list[_Run] = []
    yield started
    for r in started:
        r.stop()


def test_lockstep_command_is_the_control_step_of_the_peers_heard(
        paper_dict: dict[str, Any], runs: list[_Run]):
    run = _Run(_config(paper_dict))
    runs.append(run)
    st = run.state(0, 0.0, 0.0, 0.3)
    run.bus.expect(KEYS.pose(cell_of(0.0, 0.0, run.cell), 1))  # pose(0) out first
    run.pose(2, 0, 100.0, 0.0)
    _, cmd = run.cmd()
    want = control_step(1, 0, 0.0, (st.x, st.y, st.theta), [2], [(100.0, 0.0)], None,
                        LawParams.of(run.cfg), peer_ticks=[0])
    assert cmd == want and cmd.neighbours == [2] and cmd.neighbour_ticks == [0]
    # Robot 3 is beyond R_s + 2 v dt: not waited for, and exactly no force when heard.
    n, _ = run.cmd()
    run.pose(3, 1, 5000.0, 0.0)
    run.pose(2, 1, 101.0, 0.0)
    run.state(1, 0.0, 0.0, 0.3)
    _, cmd1 = run.cmd(after=n + 1)
    assert cmd1 == control_step(1, 1, run.cfg.run.dt, (0.0, 0.0, 0.3), [2],
                                [(101.0, 0.0)], None, LawParams.of(run.cfg), peer_ticks=[1])


def test_a_command_the_safety_filter_stops_is_said_once(paper_dict: dict[str, Any],
                                                        runs: list[_Run]):
    """Robot 2's pose 10 cm ahead: deep inside the filter's distance, no command backs away
    fast enough, so the robot is stopped, and an event says so when the stop begins."""
    run = _Run(_config({**paper_dict, "safety": {"radius": 35.0}}))
    runs.append(run)
    law = LawParams.of(run.cfg)
    for k in range(2):
        before = len(run.bus.puts)
        run.state(k, 0.0, 0.0, 0.0)
        run.pose(2, k, 0.0, 10.0)
        _, cmd = run.cmd(after=before)
        assert cmd.stopped and cmd.intervened and (cmd.u, cmd.omega) == (0.0, 0.0)
        assert cmd == control_step(1, k, k * run.cfg.run.dt, (0.0, 0.0, 0.0), [2],
                                   [(0.0, 10.0, 0.0)], None, law, peer_ticks=[k])
        assert cmd.nominal_u != 0.0
    stops = [e for e in run.events() if e.kind is EventKind.SAFETY_STOP]
    assert [(e.id, e.tick) for e in stops] == [(1, 0)]


def test_a_peer_within_reach_that_never_speaks_is_a_missed_deadline(
        paper_dict: dict[str, Any], runs: list[_Run]):
    run = _Run(_config(paper_dict, deadline=0.2))
    runs.append(run)
    run.state(0, 0.0, 0.0, 0.0)
    _, cmd = run.cmd()
    assert cmd.neighbours == []  # computed without robot 2, after the deadline
    before = len(run.bus.puts)
    run.state(1, 0.0, 0.0, 0.0)
    run.cmd(after=before)
    missed = [e for e in run.events() if e.kind is EventKind.MISSED_DEADLINE]
    assert missed and missed[0].tick == 0 and "no pose from [2]" in missed[0].detail


def test_follower_waits_for_its_leaders_reference(paper_dict: dict[str, Any], runs: list[_Run]):
    cfg = _config(paper_dict, leader=True)
    lv = cfg.leaders[0]
    assert lv.follower == 1
    run = _Run(cfg)
    runs.append(run)
    run.pose(2, 0, 100.0, 0.0)
    run.state(0, 0.0, 0.0, 0.0)
    # Everything but the reference is there: a command now would be one without it. (A
    # bounded wait for something that must not happen; it cannot make a good agent fail.)
    with pytest.raises(AssertionError, match="no put"):
        run.bus.expect(KEYS.cmd(1), timeout=0.5)
    ref = LeaderRef(id=lv.id, follower=1, tick=0, t=0.0, x=10.0, y=20.0, theta=0.1, u=lv.u,
                    omega=lv.omega)
    run.put(KEYS.ref(lv.id), ref)
    _, cmd = run.cmd()
    assert cmd == control_step(1, 0, 0.0, (0.0, 0.0, 0.0), [2], [(100.0, 0.0)],
                               Reference.of(ref), LawParams.of(cfg), peer_ticks=[0], ref_tick=0)
    assert cmd.ref_tick == 0


def test_payloads_that_do_not_match_their_key_are_refused_and_reported(
        paper_dict: dict[str, Any], runs: list[_Run]):
    run = _Run(_config(paper_dict))
    runs.append(run)
    cell = cell_of(100.0, 0.0, run.cell)
    run.bus.put(KEYS.state(1), b"\xff not json")
    # Robot 2's pose published under robot 3's key: a spoof, not robot 3.
    run.put(KEYS.pose(cell, 3), Pose(id=2, tick=0, t=0.0, x=100.0, y=0.0, theta=0.0))
    run.put(KEYS.pose(cell, 9), Pose(id=9, tick=0, t=0.0, x=100.0, y=0.0, theta=0.0))
    run.state(0, 0.0, 0.0, 0.0)
    run.pose(2, 0, 100.0, 0.0)
    _, cmd = run.cmd()
    assert cmd.neighbours == [2]
    details = [e.detail for e in run.events() if e.kind is EventKind.MALFORMED]
    assert len(details) == 3 and run.role.malformed == 3
    assert "not a RobotState" in details[0]
    assert "Pose of id 2 on the key of id 3" in details[1]
    assert "id 9 is not in the run's config" in details[2]


def test_a_follower_whose_leader_is_gone_holds_its_last_reference_without_waiting(
        paper_dict: dict[str, Any], runs: list[_Run]):
    """The leader's token goes (the process died): the follower computes every later tick at
    once, with the last reference it heard, instead of waiting out the deadline each tick
    (the launcher stops the run: the leader is vital)."""
    cfg = _config(paper_dict, leader=True, deadline=30.0)
    lv = cfg.leaders[0]
    run = _Run(cfg)
    runs.append(run)
    leader_token = KEYS.alive("leader", 0)
    run.bus.declare(leader_token)
    ref = LeaderRef(id=lv.id, follower=1, tick=0, t=0.0, x=10.0, y=20.0, theta=0.1, u=lv.u,
                    omega=lv.omega)
    run.put(KEYS.ref(lv.id), ref)
    run.pose(2, 0, 100.0, 0.0)
    run.state(0, 0.0, 0.0, 0.0)
    n, _ = run.cmd()
    run.bus.withdraw(leader_token)
    dt = cfg.run.dt
    for k in (1, 2):
        run.pose(2, k, 100.0, 0.0)
        run.state(k, 0.0, 0.0, 0.0)
        # Within a tenth of the 30 s deadline: it did not wait for ref(k).
        n, payload = run.bus.expect(KEYS.cmd(1), after=n + 1, timeout=3.0)
        cmd = codec.decode(WheelCommand, payload, "cmd")
        assert cmd == control_step(1, k, k * dt, (0.0, 0.0, 0.0), [2], [(100.0, 0.0)],
                                   Reference.of(ref), LawParams.of(cfg), peer_ticks=[k],
                                   ref_tick=ref.tick)
        assert cmd.ref_tick == ref.tick < k  # the reference held, and the command says so
    assert not [e for e in run.events() if e.kind is EventKind.MISSED_DEADLINE]


def test_everything_of_the_last_tick_is_out_before_its_command(paper_dict: dict[str, Any],
                                                                runs: list[_Run]):
    """The world's final clock follows the last commands: what an agent publishes after its
    last command would race the end of the log. Its last status (and any event) goes first,
    and stopping it publishes nothing more."""
    cfg = _config(paper_dict, duration=0.03)
    run = _Run(cfg)
    runs.append(run)
    n = 0
    for k in range(cfg.steps + 1):
        run.pose(2, k, 100.0, 0.0)
        run.state(k, 0.0, 0.0, 0.0)
        n, _ = run.cmd(after=n)
        n += 1
    run.stop()
    runs.remove(run)
    last_cmd = n - 1
    status = [(m, codec.decode(AgentStatus, p, k)) for m, (k, p) in enumerate(run.bus.puts)
              if k == KEYS.status(1)]
    assert status[-1][1].tick == cfg.steps and status[-1][0] < last_cmd, status
    assert all(k not in (KEYS.status(1), KEYS.event("agent", 1))
               for k, _ in run.bus.puts[last_cmd:]), run.bus.puts[last_cmd:]


_FAILING_LAW = '''
def control(robot, neighbours, reference, params):
    if robot.tick in (1, 2, 4):
        raise RuntimeError("bad tick")
    return 5.0 + len(neighbours), 0.25 * robot.theta
'''


def _with_controller(paper_dict: dict[str, Any], tmp_path: Path) -> Config:
    (tmp_path / "law.py").write_text(_FAILING_LAW, encoding="utf-8")
    base = _config(paper_dict)
    return parse_config({**base.model_dump(), "controller": {"function": "law.py:control"}},
                        tmp_path)


def test_the_agent_runs_the_user_controller_and_reports_its_faults(
        paper_dict: dict[str, Any], tmp_path: Path, runs: list[_Run]):
    cfg = _with_controller(paper_dict, tmp_path)
    run = _Run(cfg)
    runs.append(run)
    controller = load_controller(cfg.controller)
    n = -1
    for k in range(6):
        run.pose(2, k, 100.0, 0.0)
        run.state(k, 0.0, 0.0, 0.3)
        n, payload = run.bus.expect(KEYS.cmd(1), after=n + 1)
        cmd = codec.decode(WheelCommand, payload, "cmd")
        want = control_step(1, k, k * cfg.run.dt, (0.0, 0.0, 0.3), [2], [(100.0, 0.0, 0.0)],
                            None, LawParams.of(cfg), controller=controller, peer_ticks=[k])
        assert cmd == want
        assert (cmd.u, cmd.omega) == ((0.0, 0.0) if k in (1, 2, 4) else (6.0, 0.075))
    assert run.bus.expect(KEYS.pose(cell_of(0.0, 0.0, run.cell), 1))
    faults = [e for e in run.events() if e.kind is EventKind.CONTROLLER_FAULT]
    assert [(e.tick, e.peer) for e in faults] == [(1, 1), (4, 1)]  # one per run of faults
    assert faults[0].detail == "controller law.py:control raised RuntimeError: bad tick"
