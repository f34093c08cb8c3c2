"""Pairs of robots closer than a radius: N_i of eq. (4) for every robot at once.

Two pieces, pure numpy:

* :func:`candidate_pairs` — a sorted-cell search (a cell list without linked lists): each
  robot gets the integer cell floor(r / h) with h a little wider than the radius, robots are
  sorted by cell key, and each robot is paired, by binary search in the sorted keys, with
  the later robots of its own cell and every robot of four of its eight neighbour cells (the
  half stencil, so each unordered pair comes up once). Any pair closer than the radius lies
  in the same or adjacent cells, so the result is a superset of the close pairs.
* :class:`VerletList` — those candidates for radius R + skin, kept while no robot has moved
  more than 0.45 skin since they were found (then every pair now closer than R was closer
  than R + skin then), so the cell search runs every few tens of ticks, not every tick.

:func:`pairs_within` filters the candidates with the very distance the control law uses
(``sqrt(dx*dx + dy*dy) < radius``, as :func:`swarm.law.gradient.gradient`), so it returns
exactly the pairs the per-robot path counts as neighbours, a pair exactly at the radius
excluded.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from numpy.typing import NDArray

__all__ = ["VerletList", "candidate_pairs", "doubling_spans", "pair_order", "pairs_within",
           "verlet_spans"]

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

# The cell side exceeds the radius by this much relative, and also spans at least this
# fraction of the largest coordinate, so rounding floor(x / h) can never put two points
# closer than the radius two cells apart (the rounding error of x / h stays below 2^-23 of a
# cell while the slack is 2^-20 of one).
_CELL_SLACK = 2.0**-20
_MAX_CELLS_PER_COORD = 2.0**30
# A Verlet list is rebuilt once a robot has moved this fraction of the skin (≤ 1/2 needed).
_REBUILD_FRACTION = 0.45


def _dense_cells(c: I64) -> I64:
    """Cell indices renumbered 0, 1, ... keeping adjacency: equal stays equal, neighbours
    (difference 1) stay neighbours, anything further apart becomes exactly 2 apart."""
    u, inv = np.unique(c, return_inverse=True)
    step = np.minimum(np.diff(u), 2)
    ranks = np.concatenate(([0], np.cumsum(step)))
    return ranks[inv.reshape(-1)]


def candidate_pairs(xy: F64, radius: float) -> tuple[I64, I64]:
    """Index pairs (i, j), i ≠ j, each unordered pair at most once, containing every pair
    with |r_i - r_j| < ``radius`` (and some farther ones, up to about 2√2 radius)."""
    n = len(xy)
    if n < 2:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty
    span = float(np.abs(xy).max())
    h = max(radius * (1.0 + _CELL_SLACK), span / _MAX_CELLS_PER_COORD)
    cells = np.floor(xy / h).astype(np.int64)
    cx, cy = _dense_cells(cells[:, 0]), _dense_cells(cells[:, 1])
    ny = int(cy.max()) + 2  # cy + 1 < ny, and cy - 1 of column cx + 1 lands on an empty row
    key = cx * ny + cy
    order = np.argsort(key, kind="stable")
    sk = key[order]
    pos = np.arange(n)
    # Half stencil: own cell (later robots only), then (0, +1), (+1, -1), (+1, 0), (+1, +1).
    starts = [pos + 1]
    ends = [np.searchsorted(sk, sk, side="right")]
    for off in (1, ny - 1, ny, ny + 1):
        starts.append(np.searchsorted(sk, sk + off, side="left"))
        ends.append(np.searchsorted(sk, sk + off, side="right"))
    s, e = np.concatenate(starts), np.concatenate(ends)
    cnt = e - s
    a = np.repeat(np.tile(pos, len(starts)), cnt)
    first = np.cumsum(cnt) - cnt  # where each run starts in the output
    b = np.repeat(s - first, cnt) + np.arange(int(cnt.sum()))
    return order[a], order[b]


def _distance(xy: F64, i: I64, j: I64) -> F64:
    """d_ij exactly as :func:`swarm.law.gradient.gradient` computes it (dx = x_i - x_j)."""
    dx = xy[i, 0] - xy[j, 0]
    dy = xy[i, 1] - xy[j, 1]
    return np.sqrt(dx * dx + dy * dy)


def pair_order(i: I64, j: I64, n: int) -> I64:
    """The order that sorts distinct pairs (i, j) of robots 0..n-1 by i, then j: what
    ``np.lexsort((j, i))`` gives (the key i·n + j is one integer per pair, so no two tie and
    any sort agrees), in one integer sort, about twice as fast."""
    return np.argsort(i * n + j)


def pairs_within(xy: F64, radius: float) -> tuple[I64, I64]:
    """Every unordered pair (i, j), i < j, with d_ij < ``radius``, sorted by (i, j)."""
    i, j = candidate_pairs(xy, radius)
    keep = _distance(xy, i, j) < radius
    lo, hi = np.minimum(i[keep], j[keep]), np.maximum(i[keep], j[keep])
    order = pair_order(lo, hi, len(xy))
    return lo[order], hi[order]


class VerletList:
    """Candidate pairs for radius R that stay valid over many ticks.

    :meth:`update` returns pairs (i, j) containing every pair now closer than R: those found
    closer than R + skin at the last rebuild, redone when some robot has moved more than
    0.45 skin since (two robots then approach by at most 0.9 skin, so a pair closer than R
    now was closer than R + skin then, with a margin that dwarfs rounding).
    """

    def __init__(self, radius: float, skin: float) -> None:
        self.radius = radius
        self.skin = skin
        self.rebuilds = 0
        self._anchor: F64 | None = None
        self._i = np.zeros(0, dtype=np.int64)
        self._j = np.zeros(0, dtype=np.int64)

    @property
    def anchor(self) -> F64 | None:
        """The positions at the last rebuild."""
        return self._anchor

    @property
    def limit2(self) -> float:
        """The squared displacement beyond which the list is rebuilt."""
        return (_REBUILD_FRACTION * self.skin) ** 2

    def update(self, xy: F64) -> tuple[I64, I64, bool]:
        """(i, j, rebuilt) for the positions ``xy`` (n, 2)."""
        if self._anchor is not None and len(self._anchor) == len(xy):
            moved = xy - self._anchor
            if float((moved * moved).sum(axis=1).max(initial=0.0)) <= self.limit2:
                return self._i, self._j, False
        i, j = self.rebuild(xy)
        return i, j, True

    def rebuild(self, xy: F64) -> tuple[I64, I64]:
        """Candidates for ``xy`` anew: every pair closer than radius + skin, sorted by (i, j)."""
        reach = self.radius + self.skin
        i, j = candidate_pairs(xy, reach)
        keep = _distance(xy, i, j) < reach
        # Sorted by i, then j: neighbouring memory for the gathers of the next ticks.
        i, j = i[keep], j[keep]
        order = pair_order(i, j, len(xy))
        self._i, self._j = i[order], j[order]
        self._anchor = xy.copy()
        self.rebuilds += 1
        return self._i, self._j


def verlet_spans(poses: F64, radius: float, skin: float, positions: int
                 ) -> Iterator[tuple[int, int, I64, I64]]:
    """(k, end, i, j) covering the ticks of ``poses`` (ticks, n, >= 2): a
    :class:`VerletList` built at tick k holds, for every tick of k..end-1, each pair then
    closer than ``radius`` among its candidates (i, j). A run's pairs are read a span at a
    time, the list built anew only where it went stale; where that is is looked for in
    spans doubling from 8 ticks up to ``positions`` robot positions, so a list valid for a
    few ticks costs a few ticks' look."""
    verlet = VerletList(radius, skin)
    k, steps = 0, len(poses)
    most = max(8, positions // max(1, poses.shape[1]))
    while k < steps:
        i, j = verlet.rebuild(poses[k, :, :2])
        anchor, end = verlet.anchor, steps
        assert anchor is not None
        for lo, hi in doubling_spans(k + 1, steps, 8, most):
            dx = poses[lo:hi, :, 0] - anchor[:, 0]
            dy = poses[lo:hi, :, 1] - anchor[:, 1]
            far = (dx * dx + dy * dy).max(axis=-1) > verlet.limit2
            if far.any():
                end = lo + int(np.argmax(far))
                break
        yield k, end, i, j
        k = end


def doubling_spans(lo: int, hi: int, first: int, most: int, *, backward: bool = False
                   ) -> Iterator[tuple[int, int]]:
    """Consecutive spans [a, b) covering lo..hi, ``first`` long and doubling up to ``most``:
    from lo upward, or with ``backward`` from hi downward (a search that expects its answer
    near where it starts reads little more than that far)."""
    span = first
    while lo < hi:
        if backward:
            start = max(lo, hi - span)
            yield start, hi
            hi = start
        else:
            stop = min(hi, lo + span)
            yield lo, stop
            lo = stop
        span = min(2 * span, most)
