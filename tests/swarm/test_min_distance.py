"""The summary's minimum distance: the cell search for many robots equals every pair."""

from __future__ import annotations

import numpy as np
import pytest

import swarm.metrics as metrics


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
