"""The summary's minimum distance: the cell search for many robots equals every pair."""

from __future__ import annotations

import numpy as np
import pytest

import swarm.analysis.metrics as metrics


@pytest.mark.parametrize(("n", "side"), [(80, 3000.0), (200, 8000.0), (100, 1e6)])
def test_cell_search_gives_what_every_pair_gives(n: int, side: float,
                                                monkeypatch: pytest.MonkeyPatch):
    """Same (d, tick, a, b), also when no pair is ever closer than the radius (1e6 side)."""
    poses = np.random.default_rng(n).uniform(-side, side, (60, n, 3))
    fast = metrics._min_distance(poses, 500.0)
    monkeypatch.setattr(metrics, "_CELL_SEARCH_FROM", 10**9)
    assert metrics._min_distance(poses, 500.0) == fast


@pytest.mark.parametrize("n", [70, 300])
def test_near_pair_search_follows_a_moving_swarm(n: int, monkeypatch: pytest.MonkeyPatch):
    """Robots that move a little each tick (the Verlet list then spans many ticks, rebuilt as
    they drift): the same (d, tick, a, b) as every pair at every tick."""
    rng = np.random.default_rng(n)
    start = rng.uniform(-40.0 * np.sqrt(n), 40.0 * np.sqrt(n), (1, n, 3))
    poses = start + np.cumsum(rng.normal(0.0, 2.0, (400, n, 3)), axis=0)
    fast = metrics._min_distance(poses, 500.0)
    assert fast[1] > 0  # not simply the first tick's
    monkeypatch.setattr(metrics, "_CELL_SEARCH_FROM", 10**9)
    assert metrics._min_distance(poses, 500.0) == fast


@pytest.mark.parametrize("last_out", [-1, 0, 5, 63, 64, 200, 1998])
def test_settle_time_is_after_the_last_tick_outside_the_band(last_out: int):
    """Searched backwards in doubling spans: the tick after the last one outside, wherever
    it falls against the spans' edges; t[0] if never outside; None if outside at the end."""
    ticks, r_d, band = 2000, 80.0, 20.0
    t = np.arange(ticks) * 0.01
    poses = np.zeros((ticks, 3, 3))
    poses[:, 1, 0] = r_d  # robots 0-1 and 1-2 at r_d, robots 0-2 at 2 r_d (not a pair here)
    poses[:, 2, 0] = 2 * r_d
    if last_out >= 0:
        poses[: last_out + 1, 2, 0] = 2 * r_d + band + 1.0  # 1-2 outside until last_out
    a, b = np.array([0, 1]), np.array([1, 2])
    want = t[last_out + 1] if last_out >= 0 else t[0]
    assert metrics._settle_time(t, poses, a, b, r_d, band) == want
    poses[-1, 2, 0] = 2 * r_d + band + 1.0
    assert metrics._settle_time(t, poses, a, b, r_d, band) is None
