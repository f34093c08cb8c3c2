"""Pose cells and lockstep waiting: the geometry of the argument in swarm.wire.cells, as numbers.

Notation of that docstring: v dt is the farthest a robot moves in one tick, s = cell_size =
R_s + 4 v dt, C(k) is robot i's cell at tick k and block(C) the 3×3 cells around C. A cell is
surely subscribed for pose(k) if it was declared by tick k-1 and is not dropped at tick k (the
agent resubscribes on state(k), maybe before the peers' pose(k) arrive): it is in a tracker's
wanted() both *before* and *after* move(p_i(k)), which contains block(C(k-1)). Wanted() after
the move alone contains block(C(k)) and so covers all of R_s around p_i(k) whatever the margin;
the coverage tests check the surely-subscribed cells (and the docstring's sharper block(C(k-1))),
which is where the margin matters.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from fractions import Fraction
from functools import cache

import numpy as np
import pytest

from swarm.config.model import load_config
from swarm.wire.cells import CellTracker, block, cell_of, cell_size, must_wait

from ...conftest import CONFIGS

CONFIG = CONFIGS / "two_leaders.toml"

Cell = tuple[int, int]

Point = tuple[float, float]


def _direction(angle: float) -> Point:
    """The unit vector at ``angle``, exact along the axes."""
    c, s = math.cos(angle), math.sin(angle)
    return (0.0 if abs(c) < 1e-15 else c, 0.0 if abs(s) < 1e-15 else s)


# 16 directions every 22.5°: the axes and the diagonals, where cell geometry is tightest.
COMPASS = [_direction(2 * math.pi * m / 16) for m in range(16)]
EIGHT = COMPASS[::2]


@dataclass(frozen=True)
class Params:
    """One (R_s, v_max, dt) and the cell size that follows."""

    R_s: float
    v: float
    dt: float

    @property
    def step(self) -> float:
        """v dt: the farthest a robot moves in one tick."""
        return self.v * self.dt

    @property
    def s(self) -> float:
        return cell_size(self.R_s, self.v, self.dt)

    @property
    def reach(self) -> float:
        """R_s + 2 v dt: whom must_wait waits for (point 4)."""
        return self.R_s + 2 * self.step


@cache
def paper() -> Params:
    """configs/two_leaders.toml (§6.2): R_s = 500 cm, dt = 0.01 s, v = 3.5 cm · 20 rad/s."""
    cfg = load_config(CONFIG)
    return Params(cfg.potential.R_s, cfg.robot.max_speed, cfg.run.dt)


OTHERS = {
    "coarse": Params(1.0, 2.0, 0.1),  # v dt = R_s / 5: robots cross edges often
    "fast": Params(1.0, 10.0, 0.1),  # v dt = R_s: the margin is most of the cell
    "dyadic": Params(512.0, 16.0, 0.25),  # v dt = 4, s = 528: every sum and boundary is exact
}
DYADIC = OTHERS["dyadic"]


@pytest.fixture(scope="module", params=["paper", *OTHERS])
def prm(request: pytest.FixtureRequest) -> Params:
    return paper() if request.param == "paper" else OTHERS[request.param]


def _at(p: Point, r: float, u: Point) -> Point:
    """p + r u."""
    return (p[0] + r * u[0], p[1] + r * u[1])


def _cell(p: Point, s: float) -> Cell:
    return cell_of(p[0], p[1], s)


def _dist(a: Point, b: Point) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


class _Draws:
    """Uniform [0, 1) numbers from a seeded Generator, drawn in bulk (plain floats are fast)."""

    def __init__(self, seed: int) -> None:
        self._rng = np.random.default_rng(seed)
        self._left: list[float] = []

    def __call__(self, lo: float = 0.0, hi: float = 1.0) -> float:
        if not self._left:
            self._left = self._rng.random(4096).tolist()
        return lo + (hi - lo) * self._left.pop()

    def unit(self) -> Point:
        return _direction(self(-math.pi, math.pi))

    def moved(self, p: Point, most: float) -> Point:
        """p moved at most ``most`` in a random direction (a third of the moves exactly that)."""
        return _at(p, most if self() < 1 / 3 else self(0.0, most), self.unit())


def _edge_values(x0: float, step: float) -> list[float]:
    """Coordinates at, one ulp around, and up to a step either side of the edge x0."""
    return [
        x0 - step, x0 - step / 2, math.nextafter(x0, -math.inf), x0,
        math.nextafter(x0, math.inf), x0 + step / 2,
    ]


@dataclass(frozen=True)
class Tick:
    """Robot i at ticks k-3..k (each step at most v dt) and its peers at k-1 and k."""

    me: list[Point]
    prev: list[Point]
    now: list[Point]

    def tracker(self, s: float, upto: int) -> tuple[set[Cell], set[Cell]]:
        """A tracker moved along me[0..upto]: (wanted before the last move, wanted after it)."""
        t = CellTracker(s, *self.me[0])
        for p in self.me[1:upto]:
            t.move(*p)
        before = t.wanted()
        return before, t.move(*self.me[upto])


def _random_ticks(prm: Params, seed: int, n: int = 150) -> Iterator[Tick]:
    """Random ticks, p_i(k-1) mostly near an edge or a corner so that i crosses it at k.

    Peers are within R_s of p_i(k) (a quarter exactly at R_s, up to the last bit); each moved
    at most v dt since k-1.
    """
    draw = _Draws(seed)
    s, step = prm.s, prm.step
    for _ in range(n):
        cx, cy = math.floor(draw(-4, 4)) * s, math.floor(draw(-4, 4)) * s
        kind = draw()
        if kind < 1 / 3:  # anywhere in a cell
            p1 = (cx + draw(0.0, s), cy + draw(0.0, s))
        elif kind < 2 / 3:  # within two steps of a corner
            p1 = (cx + draw(-2 * step, 2 * step), cy + draw(-2 * step, 2 * step))
        else:  # within two steps of a vertical edge
            p1 = (cx + draw(-2 * step, 2 * step), cy + draw(0.0, s))
        p2, p0 = draw.moved(p1, step), draw.moved(p1, step)
        me = [draw.moved(p0, step), p0, p1, p2]
        now = [
            _at(p2, prm.R_s if draw() < 0.25 else prm.R_s * math.sqrt(draw()), draw.unit())
            for _ in range(12)
        ]
        prev = [draw.moved(q, step) for q in now]
        yield Tick(me, prev, now)


def _edge_ticks(prm: Params) -> Iterator[Tick]:
    """Adversarial ticks: i starts at or next to a corner and moves v dt along one of 8 directions
    (so it crosses an edge or the corner at k); peers sit exactly R_s from p_i(k) in 16
    directions and were v dt farther out at k-1 (the worst case for points 3 and 4)."""
    s, step = prm.s, prm.step
    for corner in ((0.0, 0.0), (-s, 2 * s)):
        for x in _edge_values(corner[0], step):
            for y in _edge_values(corner[1], step):
                p1 = (x, y)
                for d in EIGHT:
                    p2 = _at(p1, step, d)
                    me = [_at(p1, -2 * step, d), _at(p1, -step, d), p1, p2]
                    now = [_at(p2, prm.R_s, u) for u in COMPASS]
                    prev = [_at(q, step, u) for q, u in zip(now, COMPASS, strict=True)]
                    yield Tick(me, prev, now)


@cache
def _all_ticks(prm: Params) -> tuple[Tick, ...]:
    return (*_random_ticks(prm, seed=20240611), *_edge_ticks(prm))


# --- block ------------------------------------------------------------------------------------


@pytest.mark.parametrize("cell", [(0, 0), (3, -2), (-1, -1), (-7, 12)])
def test_block_is_the_nine_cells_within_one_of_the_cell(cell: Cell) -> None:
    """block(C) is exactly the cells at Chebyshev distance at most 1 from C, C included."""
    cx, cy = cell
    near = {
        (x, y) for x in range(cx - 3, cx + 4) for y in range(cy - 3, cy + 4)
        if max(abs(x - cx), abs(y - cy)) <= 1
    }
    assert block(cell) == near
    assert len(block(cell)) == 9
    assert cell in block(cell)


def test_block_is_symmetric() -> None:
    """a ∈ block(b) exactly when b ∈ block(a)."""
    cells = [(x, y) for x in range(-3, 3) for y in range(-3, 3)]
    for a in cells:
        for b in cells:
            assert (a in block(b)) == (b in block(a))


@pytest.mark.parametrize(
    ("offset", "size"),
    [((0, 0), 9), ((1, 0), 12), ((0, -1), 12), ((1, 1), 14), ((-1, 1), 14), ((2, 0), 15),
     ((2, 1), 16), ((2, 2), 17), ((3, 0), 18)],
)
def test_union_of_two_blocks_has_the_size_geometry_dictates(offset: Cell, size: int) -> None:
    """|block(a) ∪ block(b)| = 18 - (3 - |dx|)(3 - |dy|) for |dx|, |dy| ≤ 3: 12 across an edge,
    14 (not 15) diagonally across a corner."""
    dx, dy = offset
    assert 18 - max(0, 3 - abs(dx)) * max(0, 3 - abs(dy)) == size
    assert len(block((5, -5)) | block((5 + dx, -5 + dy))) == size


# --- cell_of and cell_size --------------------------------------------------------------------


def test_cell_of_floors_at_edges_and_negative_coordinates(prm: Params) -> None:
    """cell_of floors (not truncates): an edge belongs to the cell above it, -0.0 to cell 0."""
    s = prm.s
    cases = [  # a list, not a dict: 0.0 and -0.0 are equal keys
        (0.0, 0), (-0.0, 0), (s, 1), (-s, -1), (s / 2, 0), (-s / 2, -1), (2 * s, 2),
        (math.nextafter(s, 0.0), 0), (math.nextafter(-s, 0.0), -1),
        (math.nextafter(-s, -math.inf), -2), (math.nextafter(s, math.inf), 1),
        (-1e-9 * s, -1), (1e-9 * s, 0),
    ]
    for x, c in cases:
        assert cell_of(x, 0.5 * s, s) == (c, 0), x
        assert cell_of(-0.5 * s, x, s) == (-1, c), x


def test_cell_of_axes_are_independent_and_ints(prm: Params) -> None:
    """Each coordinate is binned on its own, and the cell is ints (they end up in key strings)."""
    rng = np.random.default_rng(1)
    for x, y in rng.uniform(-50 * prm.s, 50 * prm.s, (200, 2)):
        cx, cy = cell_of(float(x), float(y), prm.s)
        assert type(cx) is int and type(cy) is int
        assert cell_of(float(x), 0.0, prm.s)[0] == cx
        assert cell_of(0.0, float(y), prm.s)[1] == cy


def test_cell_of_is_the_exact_floor_away_from_edges(prm: Params) -> None:
    """For random points, cell_of is the floor of the exact quotient x / s."""
    rng = np.random.default_rng(2)
    s = Fraction(prm.s)
    for x in rng.uniform(-1000 * prm.s, 1000 * prm.s, 500):
        assert cell_of(float(x), 0.0, prm.s)[0] == math.floor(Fraction(float(x)) / s)


def test_cell_of_with_a_power_of_two_size_is_exact_at_edges() -> None:
    """With s a power of two x / s is exact, so c s ≤ x < (c + 1) s holds to the bit."""
    s = 256.0
    for k in range(-50, 50):
        for x in _edge_values(k * s, 1.0):
            if 0.0 < abs(x) < 1e-300:
                continue  # x / s underflows to -0.0: the bounded case below
            c = cell_of(x, 0.0, s)[0]
            assert c * s <= x < (c + 1) * s


def _near_edges(s: float) -> list[float]:
    return [x for k in range(-300, 300) for x in _edge_values(k * s, 0.0)[2:5]]


def test_cell_of_rounding_is_at_most_one_cell_up_and_only_at_an_edge() -> None:
    """floor(fl(x / s)) is the exact floor, or one more when x is within rounding of that edge.

    Every other property here has v dt of slack against this, since all parties bin a pose with
    the same cell_of."""
    s = paper().s
    for x in _near_edges(s):
        c, exact = cell_of(x, 0.0, s)[0], math.floor(Fraction(x) / Fraction(s))
        assert c in (exact, exact + 1)
        if c != exact:
            assert abs(c * s - x) <= 4 * math.ulp(max(abs(x), s))


def test_cell_size_is_R_s_plus_four_steps(prm: Params) -> None:
    """s = R_s + 4 v dt, which leaves the slack points 2 and 3 use: s > R_s + 3 v dt > R_s."""
    assert prm.s == pytest.approx(prm.R_s + 4 * prm.v * prm.dt, rel=1e-15)
    assert prm.s > prm.R_s + 3 * prm.step > prm.R_s + prm.step > prm.R_s
    assert cell_size(prm.R_s, 0.0, prm.dt) == prm.R_s


def test_paper_numbers() -> None:
    """two_leaders.toml: R_s = 500 cm, v = 3.5 cm × 20 rad/s = 70 cm/s, dt = 0.01 s: s = 502.8."""
    p = paper()
    assert (p.R_s, p.v, p.dt) == (500.0, pytest.approx(70.0), 0.01)
    assert p.s == pytest.approx(502.8)


# --- CellTracker ------------------------------------------------------------------------------


def _xs(cells: set[Cell]) -> set[int]:
    return {c[0] for c in cells}


def _ys(cells: set[Cell]) -> set[int]:
    return {c[1] for c in cells}


def test_tracker_starts_with_the_block_of_its_cell(prm: Params) -> None:
    """Before any move the tracker wants block(C(0)), 9 cells, also at negative edges."""
    s = prm.s
    for x, y, cell in [(0.5 * s, 0.5 * s, (0, 0)), (-0.0, -s, (0, -1)), (-3.5 * s, 2 * s, (-4, 2))]:
        t = CellTracker(s, x, y)
        assert t.cell == cell
        assert t.wanted() == block(cell)


def test_tracker_moving_within_a_cell_keeps_nine(prm: Params) -> None:
    """Moves that stay in the cell (even to its very edges) keep exactly block(C)."""
    s = prm.s
    t = CellTracker(s, 0.5 * s, 0.5 * s)
    for x, y in [(0.0, 0.0), (math.nextafter(s, 0.0), 0.0), (0.0, math.nextafter(s, 0.0)),
                 (0.25 * s, 0.75 * s)]:
        assert t.move(x, y) == block((0, 0))
        assert t.wanted() == block((0, 0))


@pytest.mark.parametrize(
    ("to", "new_cell", "size"),
    [((1.0, 0.5), (1, 0), 12), ((-1e-9, 0.5), (-1, 0), 12), ((0.5, 1.0), (0, 1), 12),
     ((0.5, -1e-9), (0, -1), 12), ((1.0, 1.0), (1, 1), 14), ((-1e-9, -1e-9), (-1, -1), 14),
     ((1.0, -1e-9), (1, -1), 14)],
)
def test_tracker_crossing_an_edge_wants_both_blocks(
    prm: Params, to: tuple[float, float], new_cell: Cell, size: int
) -> None:
    """Crossing an edge (in x, in y, or diagonally at a corner) wants block(old) ∪ block(new):
    a 3×4 rectangle across an edge, the 14 cells of two overlapping blocks across a corner."""
    s = prm.s
    t = CellTracker(s, 0.5 * s, 0.5 * s)
    got = t.move(to[0] * s, to[1] * s)
    assert t.cell == new_cell
    assert got == t.wanted() == block((0, 0)) | block(new_cell)
    assert len(got) == size
    if size == 12:  # a 3 × 4 rectangle
        assert sorted([len(_xs(got)), len(_ys(got))]) == [3, 4]
        assert len(got) == len(_xs(got)) * len(_ys(got))


def test_tracker_forgets_the_block_from_two_ticks_ago(prm: Params) -> None:
    """After two moves only block(C(k)) ∪ block(C(k-1)) is wanted: block(C(k-2)) is dropped."""
    s = prm.s
    t = CellTracker(s, 0.5 * s, 0.5 * s)
    t.move(1.5 * s, 0.5 * s)
    got = t.move(2.5 * s, 0.5 * s)
    assert got == block((1, 0)) | block((2, 0))
    assert _xs(got) == {0, 1, 2, 3}
    assert not {(-1, -1), (-1, 0), (-1, 1)} & got
    # Back and forth: the old cell is wanted again, and a further move within it drops the other.
    t = CellTracker(s, 0.5 * s, 0.5 * s)
    t.move(0.5 * s, 1.5 * s)
    assert t.move(0.5 * s, 0.5 * s) == block((0, 0)) | block((0, 1))
    assert t.move(0.25 * s, 0.25 * s) == block((0, 0))


# --- point 2: every neighbour at k is heard -----------------------------------------------------


def test_every_neighbour_is_in_the_block_subscribed_a_tick_earlier(prm: Params) -> None:
    """Point 2: a peer within R_s of p_i(k) publishes pose(k) in block(C(k-1)), which was
    declared at k-1 and so is in effect; hence also in wanted() before and after move(p_i(k))."""
    s, checked = prm.s, 0
    for tick in _all_ticks(prm):
        in_effect, after = tick.tracker(s, upto=3)
        old = block(_cell(tick.me[2], s))
        for q in tick.now:
            assert _dist(q, tick.me[3]) <= prm.R_s * (1 + 1e-12)
            c = _cell(q, s)
            assert c in old, (tick.me[2:], q)
            assert c in in_effect and c in after
            checked += 1
    assert checked > 10_000


def test_cell_size_R_s_leaves_out_a_neighbour_when_crossing_an_edge() -> None:
    """Point 2 needs the margin: with s = R_s, robot i moving v dt across the edge x = 0 has a
    neighbour 499.9 cm away in a cell outside every block it held before the move; only the
    block declared at k (too late for pose(k)) holds it. With s = R_s + 4 v dt it is heard."""
    p = paper()
    p1, p2 = (0.5, 250.0), (0.5 - p.step, 250.0)  # p_i(k-1) in cell 0, p_i(k) in cell -1
    peer = (p2[0] - (p.R_s - 0.1), 250.0)  # p_j(k), within R_s of p_i(k)
    assert _dist(p1, p2) <= p.step and _dist(peer, p2) < p.R_s

    bare = CellTracker(size=p.R_s, x=p1[0], y=p1[1])
    in_effect = bare.wanted()
    assert _cell(peer, p.R_s) == (-2, 0)
    assert _cell(peer, p.R_s) not in in_effect
    assert _cell(peer, p.R_s) in bare.move(*p2)

    good = CellTracker(size=p.s, x=p1[0], y=p1[1])
    assert _cell(peer, p.s) == (-1, 0)
    assert _cell(peer, p.s) in good.wanted()


# --- point 3: every candidate's pose(k-1) is known -----------------------------------------------


def test_every_candidate_pose_of_the_previous_tick_is_heard(prm: Params) -> None:
    """Point 3: a peer within R_s of p_i(k) at k published pose(k-1) in block(C(k-2)), which is
    declared by k-2 and kept at k-1 (wanted() before and after move(p_i(k-1)))."""
    s = prm.s
    for tick in _all_ticks(prm):
        in_effect, kept = tick.tracker(s, upto=2)
        older = block(_cell(tick.me[1], s))
        for q in tick.prev:
            c = _cell(q, s)
            assert c in older, (tick.me[1:], q)
            assert c in in_effect and c in kept


# --- point 4: whom to wait for ------------------------------------------------------------------


def test_must_wait_includes_every_neighbour(prm: Params) -> None:
    """Point 4: a peer within R_s of p_i(k) that moved at most v dt since k-1 is waited for."""
    for tick in _all_ticks(prm):
        known = dict(enumerate(tick.prev))
        assert must_wait(*tick.me[3], known, prm.R_s, prm.v, prm.dt) == set(known)


def test_peers_not_waited_for_are_beyond_R_s(prm: Params) -> None:
    """Point 4, converse: a peer not waited for is more than R_s (indeed R_s + v dt) from p_i(k)
    at k, whichever way it moved (at most v dt) since k-1, so it contributes nothing."""
    draw = _Draws(3)
    R, step, skipped = prm.R_s, prm.step, 0
    for _ in range(100):
        me = (draw(-3 * prm.s, 3 * prm.s), draw(-3 * prm.s, 3 * prm.s))
        prev = [_at(me, draw(R - step, R + 4 * step), draw.unit()) for _ in range(8)]
        prev += [_at(me, prm.reach, u) for u in COMPASS]
        need = must_wait(*me, dict(enumerate(prev)), R, prm.v, prm.dt)
        for j, q in enumerate(prev):
            if j not in need:
                skipped += 1
                inward = [_at(q, -step, u) for u in EIGHT]
                for now in [draw.moved(q, step), draw.moved(q, step), *inward]:
                    assert _dist(now, me) >= R + step * (1 - 1e-9), (me, q, now)
    assert skipped > 1000


def test_every_peer_waited_for_is_heard(prm: Params) -> None:
    """No stall: a peer waited for at k (pose(k-1) within R_s + 2 v dt of p_i(k)) publishes
    pose(k) in block(C(k-1)), because |p_j(k) - p_i(k-1)| < R_s + 4 v dt = s. Worst case: i moves
    v dt towards j, and j, just inside the margin, moves v dt away, at edges and corners."""
    s, step, draw, checked = prm.s, prm.step, _Draws(4), 0
    rim = prm.reach * (1 - 1e-12)
    for tick in _edge_ticks(prm):
        p1, p2 = tick.me[2], tick.me[3]
        d = ((p2[0] - p1[0]) / step, (p2[1] - p1[1]) / step)
        prev = [_at(p2, rim, u) for u in (d, *EIGHT)]
        prev += [_at(p2, draw(0.0, prm.reach), draw.unit()) for _ in range(2)]
        need = must_wait(*p2, dict(enumerate(prev)), prm.R_s, prm.v, prm.dt)
        assert 0 in need
        in_effect, kept = tick.tracker(s, upto=3)
        held = block(_cell(p1, s))
        for j in need:
            q = prev[j]
            r = _dist(q, p2)
            away = ((q[0] - p2[0]) / r, (q[1] - p2[1]) / r) if r > 0 else (1.0, 0.0)
            for now in (_at(q, step, away), draw.moved(q, step)):
                c = _cell(now, s)
                assert c in held, (p1, p2, q, now)
                assert c in in_effect and c in kept
                checked += 1
    assert checked > 1000


def test_three_steps_of_margin_let_a_waited_for_peer_go_unheard() -> None:
    """The 4 v dt is needed for the line above: with s = R_s + 3 v dt a peer i waits for can
    publish pose(k) outside every cell i holds (i would stall until the deadline)."""
    p = DYADIC  # R_s = 512, v dt = 4: all the numbers below are exact
    p1, p2 = (1.0, 100.0), (1.0 - p.step, 100.0)  # i moves v dt to -x
    prev = (p2[0] - (p.reach - 1.0), 100.0)  # p_j(k-1) at -522: just inside R_s + 2 v dt
    now = (prev[0] - p.step, 100.0)  # p_j(k) at -526, moved v dt away
    assert must_wait(*p2, {7: prev}, p.R_s, p.v, p.dt) == {7}
    short = p.R_s + 3 * p.step
    assert _cell(now, short) not in CellTracker(short, *p1).wanted()
    assert _cell(now, p.s) in CellTracker(p.s, *p1).wanted()


def test_must_wait_boundary_is_strict() -> None:
    """A peer exactly R_s + 2 v dt away at k-1 is not waited for; one a hair closer is, along an
    axis and along a 3-4-5 diagonal, also away from the origin (dyadic numbers: reach = 520)."""
    p = DYADIC
    assert p.reach == 520.0
    for ox, oy in [(0.0, 0.0), (1000.0, -750.0), (-3 * p.s, -5 * p.s)]:
        at = {1: (ox + 520.0, oy), 2: (ox, oy - 520.0), 3: (ox + 312.0, oy + 416.0),
              4: (ox - 416.0, oy - 312.0)}
        inside = {5: (math.nextafter(ox + 520.0, -math.inf), oy), 6: (ox + 311.5, oy + 416.0),
                  7: (ox, oy), 8: (ox - 519.0, oy)}
        assert must_wait(ox, oy, {**at, **inside}, p.R_s, p.v, p.dt) == set(inside)


def test_must_wait_boundary_with_the_paper_numbers() -> None:
    """R_s = 500, v dt = 0.7: a peer 501.4 cm out (less a hair) is waited for, a hair more is not;
    the farthest a neighbour can have been at k-1 (R_s + v dt = 500.7) is well inside."""
    p = paper()
    rim = p.R_s + 2 * p.step
    known = {1: (rim * (1 - 1e-9), 0.0), 2: (rim * (1 + 1e-9), 0.0), 3: (0.0, p.R_s + p.step),
             4: (0.0, -(p.R_s + 3 * p.step))}
    assert must_wait(0.0, 0.0, known, p.R_s, p.v, p.dt) == {1, 3}


def test_must_wait_of_no_peers_is_empty() -> None:
    """Nobody known: nobody to wait for."""
    p = paper()
    assert must_wait(12.0, -7.0, {}, p.R_s, p.v, p.dt) == set()


# --- the whole argument over a run --------------------------------------------------------------


def test_lockstep_over_a_random_run_never_misses_a_neighbour(prm: Params) -> None:
    """Points 1-4 together, as agents run them: 12 robots in a 2 × 2-cell square around a corner
    walk 120 ticks at up to v dt, each with a tracker (built at its start, moved at every tick).
    Robot i surely hears pose(k) of j if j's cell is in i's wanted() from tick k-1 and from tick
    k (only those are counted as heard), and knows p_j(k-1) iff it heard pose(k-1) (at k = 0 the
    start poses stand in). Then every neighbour within R_s is waited for and heard, and every
    peer waited for is heard."""
    rng = np.random.default_rng(5)
    n, ticks, s, step = 12, 120, prm.s, prm.step
    xy = rng.uniform(-s, s, (n, 2))
    heading = rng.uniform(-math.pi, math.pi, n)
    pos: list[Point] = [(x, y) for x, y in xy.tolist()]
    trackers = [CellTracker(s, *q) for q in pos]
    known = [{j: pos[j] for j in range(n) if j != i} for i in range(n)]  # tick 0: the starts
    neighbours = 0
    for _ in range(ticks):
        before = [t.wanted() for t in trackers]  # declared at k-1 (at k = 0: at the start)
        # what state(k) makes the agent do; the cells it drops may miss pose(k)
        held = [b & t.move(*q) for b, t, q in zip(before, trackers, pos, strict=True)]
        cells = [_cell(q, s) for q in pos]
        heard = [{j for j in range(n) if j != i and cells[j] in held[i]} for i in range(n)]
        for i in range(n):
            need = must_wait(*pos[i], known[i], prm.R_s, prm.v, prm.dt)
            near = {j for j in range(n) if j != i and _dist(pos[j], pos[i]) <= prm.R_s}
            neighbours += len(near)
            assert near <= need, (i, near - need)
            assert need <= heard[i], (i, need - heard[i])
        known = [{j: pos[j] for j in heard[i]} for i in range(n)]
        heading += rng.normal(0.0, 0.6, n)
        speed = step * np.where(rng.random(n) < 0.5, 1.0, rng.random(n))
        xy = xy + speed[:, None] * np.column_stack([np.cos(heading), np.sin(heading)])
        pos = [(x, y) for x, y in xy.tolist()]
    assert neighbours > 0
