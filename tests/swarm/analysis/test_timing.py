"""Realtime timing (swarm.analysis.timing): latencies, late and stale commands, rates, the
warning."""

from __future__ import annotations

import math
from collections.abc import Callable

from swarm.analysis.timing import Timing, format_timing, late_warning
from swarm.config.model import Config

MS = 1_000_000


def test_latency_late_and_stale_per_robot(make_config: Callable[..., Config]) -> None:
    cfg = make_config([(0.0, 0.0, 0.0), (125.0, 0.0, 0.0)], run={"mode": "realtime", "dt": 0.01})
    assert cfg.realtime.control_rate == 50.0 and cfg.realtime.time_scale == 1.0
    assert cfg.control_period_ticks == 2
    t = Timing(cfg)
    assert t.period_ms == 20.0
    # robot 1: 100 commands 20 ms apart, latencies 1..100 ms; robot 2: one with no state heard
    for k in range(100):
        state = k * 20 * MS
        got = t.add(1, 2 * k, state + (k + 1) * MS, state, [2 * k - 1, 2 * k - 3])
        assert got == (float(k + 1), k + 1 > 20, 1)  # the pose 3 ticks old is stale
    assert t.add(2, 0, 5 * MS, None, []) == (None, False, 0)
    r = t.robots[1]
    assert (r.commands, r.late, r.stale) == (100, 80, 100)
    assert math.isclose(r.rate_hz, 99 / (99 * 0.020 + 99e-3))
    assert math.isclose(r.percentile(50), 50.5) and math.isclose(r.percentile(99), 99.01)
    meta = t.metadata()
    assert (meta["commands"], meta["late"]) == ("101", "80")
    lines = format_timing(meta)
    assert lines[0].startswith("realtime timing: 101 commands, state -> command p50 50.500 ms")
    assert "80 (79.21 %) later than one control period (20.000 ms)" in lines[0]
    assert lines[1].startswith("  robot 1: 100 commands at ")
    assert "80 late, 100 on stale" in lines[1]
    assert late_warning(meta, 0.5) is not None and "79.21 %" in str(late_warning(meta, 0.5))
    assert late_warning(meta, 0.8) is None
