"""A lockstep log keeps the run's last commands though the router hands the recorder the
world's final clock first (the commands come from the agents, the clock from the world)."""

from __future__ import annotations

import queue
import time
from pathlib import Path

from recorder.recorder import _await_last_commands
from runlog.logfile import LogWriter, read_log
from runlog.recording import Recording, decode_sample
from swarm.wire.codec import encode
from swarm.wire.keys import TOPICS
from swarm.wire.messages import WheelCommand, WorldClock

from .conftest import Scenario


def _cmd(i: int, tick: int) -> WheelCommand:
    return WheelCommand(id=i, tick=tick, t=0.01 * tick, w_left=0.0, w_right=0.0, u=0.0,
                        omega=0.0, theta_d=0.0, neighbours=[])


def test_commands_after_the_final_clock_are_written_and_a_missing_one_is_waited_for_briefly(
        tmp_path: Path, scenario: Scenario) -> None:
    cfg = scenario.cfg
    rec = Recording(LogWriter(tmp_path / "x.mcap"), cfg, run_id="t",
                    config_text=scenario.config_path.read_bytes())
    last, (first, *others) = cfg.steps, cfg.robot_ids
    assert rec.add(decode_sample(TOPICS.clock, encode(WorldClock(
        tick=last, t=cfg.run.duration, live=cfg.robot_ids, final=True)), time.time_ns()))
    assert rec.last_commands_missing == set(cfg.robot_ids)
    inbox: queue.SimpleQueue[object] = queue.SimpleQueue()
    for i in cfg.robot_ids:  # each robot's last command, after the clock
        inbox.put(decode_sample(TOPICS.cmd(i), encode(_cmd(i, last)), time.time_ns()))
    _await_last_commands(inbox, rec, limit=10.0)  # type: ignore[arg-type]
    assert rec.last_commands_missing == set() and inbox.empty()
    rec.finish("test")
    assert all(read_log(tmp_path / "x.mcap").counts[TOPICS.cmd(i)] == 1 for i in cfg.robot_ids)

    rec = Recording(LogWriter(tmp_path / "y.mcap"), cfg, run_id="t",
                    config_text=scenario.config_path.read_bytes())
    rec.add(decode_sample(TOPICS.clock, encode(WorldClock(
        tick=last, t=cfg.run.duration, live=cfg.robot_ids, final=True)), time.time_ns()))
    for i in others:  # the first robot's last command never comes (its deadline was missed)
        inbox.put(decode_sample(TOPICS.cmd(i), encode(_cmd(i, last)), time.time_ns()))
    t0 = time.monotonic()
    _await_last_commands(inbox, rec, limit=0.3)  # type: ignore[arg-type]
    assert rec.last_commands_missing == {first} and 0.3 <= time.monotonic() - t0 < 5
    rec.finish("test")
