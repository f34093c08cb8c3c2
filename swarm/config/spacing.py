"""The start-spacing check of a config: which robots start closer than the collision
distance c (Definition 1 requires every pair of starts farther apart)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

__all__ = ["starts_within"]


def starts_within(xy: Sequence[Sequence[float]], c: float) -> list[tuple[int, int, float]]:
    """(a, b, d) for the points a < b (list indices) d <= c apart, in order of (a, b).

    d is sqrt(dx*dx + dy*dy), the control law's distance. The robots are binned in square
    cells of side 2c (wider if the coordinates are over 2^30 cells across, so every cell
    index is a finite integer), so a pair that close is in the same or adjacent cells:
    linear in the number of robots, and no numpy (every role validates its config; an agent
    has no other use for it)."""
    extent = max((abs(v) for p in xy for v in p[:2]), default=0.0)
    side = max(2 * c, extent * 2.0**-30)
    cells: dict[tuple[int, int], list[int]] = {}
    for a, (x, y) in enumerate(xy):
        cells.setdefault((math.floor(x / side), math.floor(y / side)), []).append(a)
    close = []
    for (cx, cy), members in cells.items():
        near = [b for dx, dy in itertools.product((-1, 0, 1), repeat=2)
                for b in cells.get((cx + dx, cy + dy), ())]
        for a in members:
            xa, ya = xy[a]
            for b in near:
                if b > a:
                    dx, dy = xa - xy[b][0], ya - xy[b][1]
                    d = math.sqrt(dx * dx + dy * dy)
                    if d <= c:
                        close.append((a, b, d))
    return sorted(close)
