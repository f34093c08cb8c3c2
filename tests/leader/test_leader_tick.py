"""The leader's per-tick logic on an in-process bus (bus.testing): the test plays the world."""

from __future__ import annotations

import argparse
import threading
from typing import Any

from bus.role import Role
from bus.testing import LoopbackBus
from leader.leader import run_leader
from swarm.config.model import parse_config
from swarm.wire import codec
from swarm.wire.keys import Keys
from swarm.wire.messages import LeaderRef, WorldClock

KEYS = Keys("t")


def test_one_reference_per_tick_and_none_after_the_final_clock(paper_dict: dict[str, Any]):
    """The world's final clock repeats the last tick (its end marker): a reference in answer
    would be a second one for that tick, racing the end of the log."""
    cfg = parse_config({**paper_dict, "run": {**paper_dict["run"], "duration": 0.02}})
    assert cfg.steps == 2
    bus = LoopbackBus()
    role = Role("leader", 0, cfg, KEYS, bus.link("leader"))
    thread = threading.Thread(target=run_leader, args=(role, argparse.Namespace()))
    thread.start()
    try:
        assert role.link.await_tokens(KEYS.alive("leader", 0), bool, 10.0)
        n = 0
        for k in range(cfg.steps + 1):
            bus.put(KEYS.clock, codec.encode(WorldClock(tick=k, t=k * cfg.run.dt, live=[1])))
            n, payload = bus.expect(KEYS.ref(1), after=n)
            assert codec.decode(LeaderRef, payload, "ref").tick == k
            n += 1
        bus.put(KEYS.clock, codec.encode(WorldClock(tick=cfg.steps, t=cfg.steps * cfg.run.dt,
                                                    live=[1], final=True)))
        # The clocks are handled in order: an ordinary clock repeated after the final one is
        # answered, so once its answer is out the final clock was handled (and not answered).
        bus.put(KEYS.clock, codec.encode(WorldClock(tick=cfg.steps, t=cfg.steps * cfg.run.dt,
                                                    live=[1])))
        _, payload = bus.expect(KEYS.ref(1), after=n)
    finally:
        role.stopping.set()
        thread.join(10.0)
    ticks = [codec.decode(LeaderRef, p, "ref").tick for k, p in bus.puts if k == KEYS.ref(1)]
    assert ticks == [0, 1, 2, 2]  # the last one: the repeated ordinary clock's
