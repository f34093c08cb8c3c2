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
