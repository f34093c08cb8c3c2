"""Only the world's final clock at the run's last tick ends a recording (no Zenoh)."""

from __future__ import annotations

import time
from pathlib import Path

from runlog.logfile import LogWriter, read_log
from runlog.recording import Recording, decode_sample
from swarm.wire.codec import encode
from swarm.wire.keys import TOPICS
from swarm.wire.messages import WorldClock

from .conftest import Scenario


def test_a_final_clock_before_the_last_tick_is_a_diagnostic_not_the_end(
        tmp_path: Path, scenario: Scenario):
    cfg = scenario.cfg
    rec = Recording(LogWriter(tmp_path / "x.mcap"), cfg, run_id="t",
                    config_text=scenario.config_path.read_bytes())
    forged = WorldClock(tick=cfg.steps // 3, t=1.0, live=cfg.robot_ids, final=True)
    real = WorldClock(tick=cfg.steps, t=cfg.run.duration, live=cfg.robot_ids, final=True)
    ends = [rec.add(decode_sample(TOPICS.clock, encode(m), time.time_ns()))
            for m in (forged, real)]
    assert ends == [False, True]
    rec.finish("test")
    log = read_log(tmp_path / "x.mcap")
    diag = [m.json() for m in log.messages if m.topic == "/diagnostics/malformed"]
    assert len(diag) == 1 and f"final clock at tick {cfg.steps // 3}" in diag[0]["error"]
    assert log.counts[TOPICS.clock] == 2  # both kept on the wire channel
