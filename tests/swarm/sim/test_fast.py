"""The fast sim (swarm.sim.fast, swarm.sim.kernel, swarm.sim.sums, swarm.sim.neighbours) against
the exact one.

The per-robot path (``simulate(cfg, exact=True)``, :func:`swarm.law.control.control_step` per
robot) is the reference; the fast path runs the same law functions compiled, so it must equal
it to the bit, tick for tick. The tests marked ``exactness`` also run at every numpy dispatch
level the machine has (``tests/swarm/sim/test_exactness.py``).
"""

from __future__ import annotations

import itertools
import math
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from launcher.cli import main as swarm_main
from swarm.analysis.metrics import format_summary, summarize
from swarm.config.generate import generate_config
from swarm.config.model import Config, load_config, parse_config
from swarm.config.starts import initial_poses
from swarm.law import control, gradient, kinematics, physics
from swarm.law.params import LawParams
from swarm.sim import sums
from swarm.sim.fast import SKIN, simulate_fast
from swarm.sim.kernel import compiled
from swarm.sim.neighbours import VerletList, candidate_pairs, pair_order, pairs_within
from swarm.sim.references import leader_references
from swarm.sim.run import simulate
from swarm.sim.trajectory import Trajectory

ConfigFactory = Callable[..., Config]
PAPER = ["one_leader", "two_leaders"]
exactness = pytest.mark.exactness


def _with_duration(cfg: Config, duration: float) -> Config:
    return cfg.model_copy(update={"run": cfg.run.model_copy(update={"duration": duration})})


def _fast(cfg: Config) -> Trajectory:
    ids = cfg.robot_ids
    rows = np.array([ids.index(lv.follower) for lv in sorted(cfg.leaders, key=lambda v: v.id)],
                    dtype=np.int64)
    return simulate_fast(cfg, LawParams.of(cfg), initial_poses(cfg), *leader_references(cfg), rows)


def _assert_equal(a: Trajectory, b: Trajectory) -> None:
    """To the bit: every pose, leader pose and applied (u, ω) of every tick."""
    assert a.poses.shape == b.poses.shape
    assert np.isfinite(a.poses).all()
    for name in ("poses", "leaders", "u", "omega"):
        got, want = getattr(a, name), getattr(b, name)
        differ = np.flatnonzero((got != want).reshape(len(got), -1).any(axis=1))
        assert not len(differ), f"{name} differ from tick {differ[0]} on"


# --- the neighbour search ------------------------------------------------------------------

def _brute(xy: np.ndarray, radius: float) -> set[tuple[int, int]]:
    out = set()
    for a, b in itertools.combinations(range(len(xy)), 2):
        dx, dy = float(xy[a, 0] - xy[b, 0]), float(xy[a, 1] - xy[b, 1])
        if math.sqrt(dx * dx + dy * dy) < radius:
            out.add((a, b))
    return out


def _found(xy: np.ndarray, radius: float) -> set[tuple[int, int]]:
    i, j = pairs_within(xy, radius)
    assert (i < j).all()
    found = set(zip(i.tolist(), j.tolist(), strict=True))
    assert len(found) == len(i), "a pair came up twice"
    return found


@pytest.mark.parametrize("seed", range(6))
def test_pairs_within_equals_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    R = 500.0
    n = int(rng.integers(2, 160))
    scale = [0.3, 1.0, 3.0, 10.0][seed % 4] * R
    xy = rng.uniform(-scale, scale, size=(n, 2)) + rng.uniform(-1e4, 1e4, size=2)
    assert _found(xy, R) == _brute(xy, R)


def test_pairs_exactly_at_the_radius_cell_edges_and_negative_coordinates() -> None:
    R = 500.0
    pts = [
        (0.0, 0.0), (R, 0.0),  # exactly R apart: not neighbours
        (-300.0, -400.0),  # exactly R from the origin (3-4-5): not a neighbour of it
        (np.nextafter(R, 0.0), 1000.0), (0.0, 1000.0),  # just inside R, straddling cells
        (-R, -R), (-np.nextafter(0.0, 1.0), -R),  # on cell edges, negative side
        (1500.0, 1500.0), (1500.0, 1500.0),  # coincident: d = 0 < R
        (-1e-9, 2 * R), (R - 2e-9, 2 * R),  # across a cell edge, just inside R
        (-2000.0, 3 * R), (-2000.0 + R, 3 * R),  # exactly R along an axis
    ]
    xy = np.array(pts)
    found = _found(xy, R)
    assert found == _brute(xy, R)
    assert (0, 1) not in found and (0, 2) not in found and (11, 12) not in found
    assert (3, 4) in found and (7, 8) in found and (9, 10) in found


def test_a_lattice_on_cell_edges() -> None:
    """Points on every multiple of R, and at R/2: ties everywhere, in every quadrant."""
    R = 500.0
    g = np.arange(-4, 5) * (R / 2)
    xy = np.array([(x, y) for x in g for y in g])
    assert _found(xy, R) == _brute(xy, R)
    assert _found(xy, R + 1e-9) == _brute(xy, R + 1e-9)


def test_candidates_survive_huge_coordinates() -> None:
    rng = np.random.default_rng(7)
    xy = rng.uniform(-2000, 2000, size=(80, 2)) + 3e11
    assert _found(xy, 500.0) == _brute(xy, 500.0)


def test_fewer_than_two_robots() -> None:
    for n in (0, 1):
        i, j = candidate_pairs(np.zeros((n, 2)), 500.0)
        assert len(i) == len(j) == 0


def test_pair_order_is_lexsorts_order() -> None:
    """Distinct pairs in any order (both orientations, every robot's first and last): the one
    integer key sorts them exactly as np.lexsort((j, i)) does."""
    rng = np.random.default_rng(3)
    n = 500
    pairs = {(int(a), int(b)) for a, b in rng.integers(0, n, (4000, 2)) if a != b}
    pairs |= {(0, n - 1), (n - 1, 0), (n - 1, n - 2)}
    i, j = (np.array(c, dtype=np.int64) for c in zip(*rng.permutation(sorted(pairs)), strict=True))
    assert np.array_equal(pair_order(i, j, n), np.lexsort((j, i)))


def test_verlet_list_contains_every_close_pair_while_robots_move() -> None:
    rng = np.random.default_rng(11)
    R, skin = 500.0, 50.0
    xy = rng.uniform(-2000, 2000, size=(150, 2))
    vl = VerletList(R, skin)
    rebuilt = 0
    for _ in range(200):
        i, j, fresh = vl.update(xy)
        rebuilt += fresh
        have = set(zip(np.minimum(i, j).tolist(), np.maximum(i, j).tolist(), strict=True))
        assert _found(xy, R) <= have
        xy = xy + rng.uniform(-2.0, 2.0, size=xy.shape)  # up to 2.8 per tick
    assert 1 < rebuilt < 100 and vl.rebuilds == rebuilt


# --- the sums and the per-robot terms ------------------------------------------------------

def _hard_terms(rng: np.random.Generator, k: int) -> np.ndarray:
    """Terms whose sum cancels deeply, lies on rounding ties, or is exactly zero."""
    kind = int(rng.integers(0, 4))
    if kind == 0:  # two integers of 53 bits: their sum of 54 bits is a tie when odd
        return rng.integers(2**52, 2**53, size=2).astype(float) * 2.0**-60
    if kind == 1:  # deep cancellation over 16 decades
        v = rng.normal(size=k) * 10.0 ** rng.integers(-8, 9, size=k)
        return np.concatenate((v, -v * (1 + rng.normal(size=k) * 1e-13)))
    if kind == 2:  # exact cancellation
        v = rng.normal(size=k)
        return np.concatenate((v, -v[::-1]))
    return rng.normal(size=k) * 1e-3  # ordinary


@exactness
def test_compiled_sums_equal_fsum() -> None:
    """The compiled loop's per-robot sums, composed as in its tick loop, against math.fsum:
    terms as a pair's first member and, negated, as its second."""
    force_sums, rounded = compiled(sums.force_sums), compiled(sums.rounded)
    exact_sum, fsum_terms = compiled(sums.exact_sum), compiled(sums.fsum_terms)
    rng = np.random.default_rng(8)
    n = 301  # robot 300 is every pair's other member: the others' terms are only their own
    first, second, vals = [], [], []
    for a in range(n - 1):
        v = _hard_terms(rng, int(rng.integers(1, 60)))
        peers = np.full(len(v), n - 1)
        own = rng.random(len(v)) < 0.5  # a as first member (v) or second (-v)
        first += np.where(own, a, peers).tolist()
        second += np.where(own, peers, a).tolist()
        vals += np.where(own, v, -v).tolist()
    order = np.lexsort((np.array(second), np.array(first)))
    i, j, fx = np.array(first)[order], np.array(second)[order], np.array(vals)[order]
    fy = fx[::-1].copy()  # another set of terms, on the same pairs
    robots = np.arange(n + 1)
    by_j = np.argsort(j, kind="stable")
    i_ptr, j_ptr = np.searchsorted(i, robots), np.searchsorted(j[by_j], robots)
    partials = np.empty(64)
    fell_back = 0
    for a in range(n):
        terms_of = {"x": fx, "y": fy}
        sx, ex, mx, sy, ey, my = force_sums(fx, fy, a, i_ptr, j_ptr, by_j)
        k = int(i_ptr[a + 1] - i_ptr[a] + j_ptr[a + 1] - j_ptr[a])
        for name, (s, e, m) in {"x": (sx, ex, mx), "y": (sy, ey, my)}.items():
            t = terms_of[name]
            want = math.fsum(t[i_ptr[a]:i_ptr[a + 1]].tolist()
                             + (-t[by_j[j_ptr[a]:j_ptr[a + 1]]]).tolist())
            g, ok = rounded(s, e, k * k * m * 2.0**-104)
            if not ok:
                fell_back += 1
                g = exact_sum(t, a, k, i_ptr, j_ptr, by_j, partials)
            assert g == want, (a, name)
            assert fsum_terms(t, a, k, i_ptr, j_ptr, by_j, partials) == want, (a, name)
    assert fell_back > 0  # the hard cases took the fallback


def _angles(rng: np.random.Generator) -> list[float]:
    return np.concatenate((rng.uniform(-50, 50, 5000), np.arange(-8, 9) * math.pi,
                           np.arange(-8, 9) * math.pi / 2 + 1e-15,
                           [math.tau, -math.tau, 0.0, -0.0, 1e6, -1e6, 1e-300])).tolist()


@exactness
def test_wrap_is_the_ieee_remainder_compiled_or_not() -> None:
    rng = np.random.default_rng(2)
    fast = compiled(control.wrap)
    for a in _angles(rng):
        r = math.remainder(a, math.tau)
        want = math.pi if r == -math.pi else r
        assert control.wrap(a) == want and fast(a) == want, a


@exactness
def test_compiled_law_functions_equal_the_python_ones(configs_dir: Path) -> None:
    """Each law function compiled, against itself in Python, on the hard cases: a pair inside
    c, coincident, exactly at R_s, far; a flat gradient; a follower; saturated wheels; ω = 0."""
    rng = np.random.default_rng(9)
    cfg = load_config(configs_dir / "two_leaders.toml")
    law = LawParams.of(cfg)
    f = law.field
    pair = compiled(gradient.pair_force)
    cases = [(10.0, 0.0), (0.0, 0.0), (300.0, 400.0), (-300.0, -400.0), (5000.0, 1.0),
             (35.0, 0.0), *rng.uniform(-600, 600, (2000, 2)).tolist()]
    for dx, dy in cases:
        assert pair(dx, dy, f) == gradient.pair_force(dx, dy, f), (dx, dy)
    assert gradient.pair_force(300.0, 400.0, f)[2] is False  # exactly at R_s: out
    steer, k = compiled(control.steer), law.gains
    for _ in range(2000):
        x, y, th, gx, gy, rx, ry, rth, ru, rw = rng.normal(size=10) * 100
        flat = rng.random() < 0.1
        ref = control.Reference(rx, ry, rth, ru, rw)
        for follows in (False, True):
            args = (x, y, th, 0.0 if flat else gx / 1e4, 0.0 if flat else gy / 1e4, follows,
                    ref, k)
            assert steer(*args) == control.steer(*args), args
    step, arc = compiled(physics.wheel_step), compiled(kinematics.arc)
    b = law.body
    for _ in range(2000):
        x, y, th, wl, wr = rng.normal(size=5) * 20
        wr = wl if rng.random() < 0.2 else wr  # ω = 0: a straight line
        assert step(x, y, th, wl, wr, b) == physics.wheel_step(x, y, th, wl, wr, b)
        assert arc(x, y, th, wl, wr / 10, 0.01) == kinematics.arc(x, y, th, wl, wr / 10, 0.01)


# --- closed loop: fast vs exact ------------------------------------------------------

@pytest.fixture(scope="module")
def exact_10s(configs_dir: Path) -> dict[str, Trajectory]:
    return {name: simulate(_with_duration(load_config(configs_dir / f"{name}.toml"), 10.0),
                           exact=True) for name in PAPER}


@exactness
@pytest.mark.parametrize("name", PAPER)
def test_paper_configs_agree_over_10s(configs_dir: Path, exact_10s: dict[str, Trajectory],
                                      name: str) -> None:
    cfg = _with_duration(load_config(configs_dir / f"{name}.toml"), 10.0)
    _assert_equal(_fast(cfg), exact_10s[name])


def _generated(n: int, seed: int, duration: float, leader: bool) -> Config:
    text = generate_config(n, seed=seed, spacing=150.0, groups=1, gap=2000.0,
                           duration=duration, leader=leader, argv="test")
    return parse_config(tomllib.loads(text))


@pytest.fixture(scope="module")
def swarm30() -> tuple[Config, Trajectory]:
    cfg = _generated(30, seed=3, duration=10.0, leader=True)
    return cfg, simulate(cfg, exact=True)


@exactness
def test_generated_swarm_agrees_over_10s(swarm30: tuple[Config, Trajectory]) -> None:
    cfg, ref = swarm30
    got = _fast(cfg)
    _assert_equal(got, ref)
    # The run exercises what the neighbour search must get right: sets that switch.
    R = cfg.potential.R_s
    xy = ref.poses[:, :, :2]
    near = np.sqrt(((xy[:, :, None] - xy[:, None, :]) ** 2).sum(-1)) < R
    assert (near[1:] != near[:-1]).any()
    assert near[-1].sum(axis=1).max() - 1 >= 2
    # ... and robots move far enough for the neighbour list to be rebuilt mid-run.
    assert np.abs(xy - xy[0]).max() > 0.45 * SKIN * R


@pytest.mark.parametrize("name", PAPER)
def test_paper_configs_settle_alike_over_120s(configs_dir: Path, name: str) -> None:
    cfg = load_config(configs_dir / f"{name}.toml")
    assert cfg.run.duration == 120.0
    fast, ref = simulate(cfg), simulate(cfg, exact=True)
    assert format_summary(summarize(fast)) == format_summary(summarize(ref))
    assert summarize(fast) == summarize(ref)
    _assert_equal(fast, ref)


def _unchecked(paper_dict: dict[str, Any], robots: list[tuple[float, float, float]],
               duration: float) -> Config:
    """A config the physics checks would refuse (robots inside the barrier): the sim must
    still run it, finite."""
    data = {**paper_dict, "robots": [{"id": k + 1, "start": list(p)}
                                     for k, p in enumerate(robots)],
            "run": {**paper_dict["run"], "duration": duration}}
    return Config.model_validate(data)


@exactness
def test_collisions_never_nan(paper_dict: dict[str, Any]) -> None:
    robots = [(0.0, 0.0, 0.0), (10.0, 0.0, 1.0), (10.0, 0.0, -2.0), (60.0, 30.0, 0.5),
              (0.0, 34.0, 3.0)]
    cfg = _unchecked(paper_dict, robots, 3.0)
    got, ref = _fast(cfg), simulate(cfg, exact=True)
    assert np.isfinite(got.poses).all() and np.isfinite(got.u).all()
    _assert_equal(got, ref)


def test_no_pairs_and_one_robot(make_config: ConfigFactory) -> None:
    for robots in ([(12.0, -7.0, 2.5)], [(0.0, 0.0, 0.3), (500.0, 0.0, -1.0)]):
        cfg = make_config(robots, run={"duration": 2.0})
        got = _fast(cfg)
        assert (got.poses == got.poses[0]).all()


def test_cli_exact_and_default(tmp_path: Path, configs_dir: Path,
                               capsys: pytest.CaptureFixture[str]) -> None:
    text = (configs_dir / "two_leaders.toml").read_text().replace(
        "duration = 120.0", "duration = 2.0")
    cfg_path = tmp_path / "short.toml"
    cfg_path.write_text(text)
    outs = {}
    for flag in ([], ["--exact"]):
        out = tmp_path / f"t{len(flag)}.npz"
        assert swarm_main(["sim", str(cfg_path), "-o", str(out), "--no-progress", *flag]) == 0
        outs[len(flag)] = Trajectory.load(out)
        printed = capsys.readouterr().out
        assert ("exact per-robot path" in printed) == bool(flag)
    _assert_equal(outs[0], outs[1])
