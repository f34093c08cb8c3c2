"""The pose cells: which cell a pose is published under, which cells an agent subscribes to,
and which peers it must wait for (lockstep). Plain floats and the standard library only: the
agent, the simulator's tools and the benchmark's bare baseline share it.

Poses are published under the cell (cx, cy) = floor((x, y) / s) (:func:`cell_of`). An agent
at p in cell C that subscribes to the 3×3 block around C hears every peer within s of p,
since p lies in the block's centre cell. The argument that lockstep never misses a
neighbour, with v the largest linear speed the wheel limit allows and s = R_s + 4 v dt
(:func:`cell_size`):

1. *Subscriptions in effect.* At tick k the agent holds block(C(k)) ∪ block(C(k-1)).
   block(C(k-1)) was declared at tick k-1 before the agent sent cmd(k-1); the world sends
   state(k) to anybody only after receiving cmd(k-1), and all traffic goes through one
   router in order, so that subscription is in effect for every pose(k) and pose(k-1).
2. *Every neighbour at k is heard.* A peer j within R_s of p_i(k) is within
   R_s + v dt < s of p_i(k-1), so its pose(k) falls in block(C(k-1)).
3. *Every candidate is known in time.* The router delivers to agent i, in order, the
   pose(k-1) of every peer in its blocks before state(k) (those poses were published before
   the commands the world waited for). So when state(k) arrives, the agent knows where
   every peer within R_s + 3 v dt of p_i(k-2) was at k-1, which includes every peer that
   could be within R_s at k (|p_j(k-1) - p_i(k)| < R_s + v dt, and p_i moved at most 2 v dt).
4. *Whom to wait for.* So the agent waits at tick k for pose(k) of exactly the peers whose
   pose(k-1) is within R_s + 2 v dt of p_i(k) (a margin of one v dt for rounding);
   any other peer is at least R_s away at k and contributes exactly nothing (J' = 0 from
   R_s on). At tick 0 the config's start poses stand in for pose(-1).
"""

from __future__ import annotations

import math

__all__ = ["Cell", "CellTracker", "block", "cell_of", "cell_size", "must_wait"]

Cell = tuple[int, int]


def cell_of(x: float, y: float, size: float) -> Cell:
    """The spatial cell (cx, cy) = floor((x, y) / s) a pose is published under."""
    return math.floor(x / size), math.floor(y / size)


def cell_size(R_s: float, v_max: float, dt: float) -> float:
    """Cell edge s: R_s plus a margin of 4 v_max dt (the lockstep argument above)."""
    return R_s + 4 * v_max * dt


def block(cell: Cell) -> set[Cell]:
    """The 3×3 block of cells around ``cell``."""
    cx, cy = cell
    return {(cx + dx, cy + dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)}


class CellTracker:
    """The set of cells to subscribe to: block of this tick's cell ∪ block of the last one."""

    def __init__(self, size: float, x: float, y: float) -> None:
        self.size = size
        self.cell = cell_of(x, y, size)
        self._previous = self.cell
        self._wanted = frozenset(block(self.cell))

    def wanted(self) -> frozenset[Cell]:
        return self._wanted

    def move(self, x: float, y: float) -> frozenset[Cell]:
        """Advance to this tick's position; returns the cells wanted now (the same set object
        as the tick before while the robot is in the cell it was in then and before)."""
        cell = cell_of(x, y, self.size)
        if not cell == self.cell == self._previous:
            self._previous, self.cell = self.cell, cell
            self._wanted = frozenset(block(cell) | block(self._previous))
        return self._wanted


def must_wait(
    x: float,
    y: float,
    last_known: dict[int, tuple[float, float]],
    R_s: float,
    v_max: float,
    dt: float,
) -> set[int]:
    """Peers whose previous-tick position is within R_s + 2 v dt of (x, y) (point 4 above)."""
    reach = R_s + 2 * v_max * dt
    return {j for j, (px, py) in last_known.items() if math.hypot(px - x, py - y) < reach}
