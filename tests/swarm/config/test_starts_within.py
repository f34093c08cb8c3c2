"""The config's start-spacing check (swarm.config.spacing.starts_within) against every pair."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from swarm.config.spacing import starts_within


def _every_pair(xy: list[tuple[float, float]], c: float) -> list[tuple[int, int, float]]:
    out = []
    for a, b in itertools.combinations(range(len(xy)), 2):
        dx, dy = xy[a][0] - xy[b][0], xy[a][1] - xy[b][1]
        d = math.sqrt(dx * dx + dy * dy)
        if d <= c:
            out.append((a, b, d))
    return out


@pytest.mark.parametrize("seed", range(10))
def test_same_pairs_as_every_pair(seed: int) -> None:
    """Dense random starts (many pairs within c), some on the cell edges (multiples of 2c)
    and some exactly c apart: the same pairs, distances and order as checking all pairs."""
    rng = np.random.default_rng(seed)
    c = float(rng.uniform(5, 40))
    xy = [tuple(p) for p in rng.uniform(-8 * c, 8 * c, (150, 2)).tolist()]
    xy += [(2 * c * k, 2 * c * m) for k, m in rng.integers(-3, 4, (20, 2)).tolist()]
    xy += [(x + c, y) for x, y in xy[:10]]
    want = _every_pair(xy, c)
    assert len(want) > 20
    assert starts_within(xy, c) == want


def test_none_close() -> None:
    assert starts_within([(0.0, 0.0), (100.0, 0.0), (0.0, -100.0)], 35.0) == []
