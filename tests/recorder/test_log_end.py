"""A log ends at the world's final clock: what reaches the recorder after it (roles leaving
the run, a stray message) is not part of the run and is not written, so identical runs give
identical logs. The real recorder loop (recorder.process.record) on an in-process bus."""

from __future__ import annotations

import argparse
import threading
from pathlib import Path

from bus.role import Role
from bus.testing import LoopbackBus
from recorder.process import record
from runlog.logfile import LogWriter, read_log
from runlog.recording import Recording
from swarm.codec import encode
from swarm.keys import Keys
from swarm.messages import WorldClock

from .conftest import Scenario


def test_nothing_after_the_final_clock_is_written(tmp_path: Path, scenario: Scenario):
    cfg, keys = scenario.cfg, Keys("t")
    bus = LoopbackBus()
    bus.declare(keys.alive("world", 0))
    rec = Recording(LogWriter(tmp_path / "x.mcap"), cfg, run_id="t",
                    config_text=scenario.config_path.read_bytes())
    role = Role("recorder", 0, cfg, keys, bus.link("recorder"))
    done: list[int] = []
    loop = threading.Thread(target=lambda: done.append(
        record(role, argparse.Namespace(recording=rec, trajectory=None))))
    loop.start()
    assert role.link.await_tokens(keys.alive("recorder", 0), bool, 10.0)
    for topic, msg in scenario.messages:
        bus.put(f"{keys.root}/{topic}", encode(msg))
    final = WorldClock(tick=cfg.steps, t=cfg.run.duration, live=cfg.robot_ids, final=True)
    bus.put(keys.clock, encode(final))
    # Right behind the end marker, while the loop still writes the run's ~1,800 messages:
    # the world leaving, and a message sent after the end (a late status, say).
    bus.withdraw(keys.alive("world", 0))
    bus.put(keys.clock, encode(WorldClock(tick=cfg.steps, t=cfg.run.duration, live=[])))
    loop.join(30.0)
    assert done == [0]
    log = read_log(tmp_path / "x.mcap")
    assert log.finished
    order = [m.topic for m in log.messages]
    assert log.counts[keys.topic(keys.clock)] == cfg.steps + 2  # every tick's, and the final
    end = max(n for n, t in enumerate(order) if t == keys.topic(keys.clock))
    assert not [t for t in order[end + 1:] if not t.startswith("/")], order[end + 1:]
    members = [m.json() for m in log.messages if m.topic == "/diagnostics/liveliness"]
    assert not [m for m in members if m["role"] == "world" and not m["alive"]], members
