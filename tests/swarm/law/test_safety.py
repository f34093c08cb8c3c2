"""The safety filter as mathematics: the QP's solution keeps every row and is optimal (KKT,
and no better point on a fine grid), the nominal passes untouched when nothing is near, an
empty polygon stops the robot, and the barrier condition holds along a closed loop."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from swarm.config.model import parse_config
from swarm.law.params import LawParams, Safety
from swarm.law.physics import wheel_step
from swarm.law.safety import (
    INTERVENED,
    PASSED,
    STOPPED,
    barrier_row,
    feasible,
    safety_filter,
    solve,
)
from swarm.law.wheels import unicycle_to_wheels

CONFIGS = Path(__file__).parents[3] / "configs"


def _doc(**safety: object) -> dict[str, object]:
    doc = tomllib.loads((CONFIGS / "one_leader.toml").read_text())
    doc["safety"] = {"radius": 35.0, **safety}
    return doc


def _law(**safety: object) -> LawParams:
    return LawParams.of(parse_config(_doc(**safety)))


def _kkt(z: tuple[float, float], t: tuple[float, float], a1: list[float], a2: list[float],
         b: list[float], m: int) -> None:
    """z - t = -Σ λ_k a_k over the active rows, λ_k ≥ 0 (least squares on the active set)."""
    active = [k for k in range(m) if abs(a1[k] * z[0] + a2[k] * z[1] - b[k])
              <= 1e-7 * (abs(b[k]) + abs(a1[k] * z[0]) + abs(a2[k] * z[1]) + 1e-12)]
    g = np.array([t[0] - z[0], t[1] - z[1]])
    if not active:
        assert np.allclose(g, 0.0, atol=1e-9)
        return
    A = np.array([[a1[k], a2[k]] for k in active]).T
    lam, *_ = np.linalg.lstsq(A, g, rcond=None)
    assert np.allclose(A @ lam, g, atol=1e-6 * (1 + np.abs(g).max()))
    assert (lam >= -1e-9).all()


def _random_polygon(rng: np.random.Generator, m: int) -> tuple[list[float], list[float],
                                                                list[float]]:
    ang = rng.uniform(0, 2 * math.pi, m)
    return (np.cos(ang).tolist(), np.sin(ang).tolist(), rng.uniform(-1.0, 2.0, m).tolist())


@pytest.mark.parametrize("seed", range(40))
def test_solution_is_feasible_optimal_and_beats_a_grid(seed: int) -> None:
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 8))
    a1, a2, b = _random_polygon(rng, m)
    t = (float(rng.uniform(-4, 4)), float(rng.uniform(-4, 4)))
    z1, z2, ok = solve(*t, a1, a2, b, m)
    g = np.linspace(-6, 6, 601)
    gx, gy = np.meshgrid(g, g)
    inside = np.ones_like(gx, dtype=bool)
    for k in range(m):
        inside &= a1[k] * gx + a2[k] * gy <= b[k]
    if not ok:  # empty to the grid's resolution too (the polygon lies within |z| < 6)
        assert not inside.any()
        return
    assert feasible(z1, z2, a1, a2, b, m)
    _kkt((z1, z2), t, a1, a2, b, m)
    cost = (z1 - t[0]) ** 2 + (z2 - t[1]) ** 2
    grid_costs = (gx - t[0]) ** 2 + (gy - t[1]) ** 2
    if inside.any():
        assert cost <= grid_costs[inside].min() + 1e-12


def test_infeasible_polygon_has_no_solution() -> None:
    # z_1 <= -1 and -z_1 <= -1 (z_1 >= 1): empty.
    assert solve(0.0, 0.0, [1.0, -1.0], [0.0, 0.0], [-1.0, -1.0], 2) == (0.0, 0.0, False)


def test_ties_are_broken_the_same_way_every_call() -> None:
    # Two identical rows: both single-row candidates tie; the result is the first, always.
    a1, a2, b = [1.0, 1.0], [1.0, 1.0], [0.0, 0.0]
    first = solve(1.0, 1.0, a1, a2, b, 2)
    assert first == (0.0, 0.0, True)
    assert all(solve(1.0, 1.0, a1, a2, b, 2) == first for _ in range(3))


def test_nominal_passes_untouched_when_nothing_is_near() -> None:
    law = _law()
    u, w, verdict = safety_filter(123.456, -0.789, (0.0, 0.0, 0.3),
                                  [(300.0, 0.0, 1.0), (0.0, -400.0, 2.0)], law.safety, law.body)
    assert (u, w, verdict) == (123.456, -0.789, PASSED)


def test_approaching_head_on_is_slowed_within_the_wheel_limits() -> None:
    law = _law()
    sf, body = law.safety, law.body
    # Robot at the origin heading +y (θ = 0), a neighbour 60 ahead facing it: full speed ahead.
    u, w, verdict = safety_filter(500.0, 0.0, (0.0, 0.0, 0.0), [(0.0, 60.0, math.pi)], sf, body)
    assert verdict == INTERVENED
    assert u < body.r * body.max_wheel_speed
    wl, wr = unicycle_to_wheels(u, w, body.r, body.L)
    assert max(abs(wl), abs(wr)) <= body.max_wheel_speed * (1 + 1e-9)
    a1, a2, b, binds = barrier_row(0.0, 0.0, 0.0, 1.0, 0.0, 60.0, math.pi, sf)
    assert binds and a1 * u + a2 * sf.d * w <= b + 1e-9 * abs(b)


def test_already_too_close_and_boxed_in_stops() -> None:
    law = _law()
    sf = law.safety
    # Neighbours on every side, inside the projected safety distance: no command keeps all.
    peers = [(0.0, 20.0, math.pi), (0.0, -20.0, 0.0), (20.0, 0.0, 0.5), (-20.0, 0.0, -0.5)]
    assert safety_filter(30.0, 0.2, (0.0, 0.0, 0.0), peers, sf, law.body) == (0.0, 0.0, STOPPED)


def test_a_far_neighbour_adds_no_row() -> None:
    sf = _law().safety
    far = math.sqrt(sf.reach2)
    assert not barrier_row(0.0, 0.0, 0.0, 1.0, far, 0.0, 0.0, sf)[3]
    assert barrier_row(0.0, 0.0, 0.0, 1.0, far * 0.999, 0.0, 0.0, sf)[3]


def test_beyond_the_reach_no_command_within_the_wheel_limits_breaks_a_row() -> None:
    """The reach is what makes leaving far neighbours out exact: at the reach the row holds
    at every vertex of the wheel-limit polygon, so for every command within it."""
    sf = _law(projection=3.0).safety  # κ = L/2d > 1: the polygon's far vertex is on z_2
    far = math.sqrt(sf.reach2) * (1 + 1e-12)
    everywhere = sf._replace(reach2=math.inf)  # the row itself, however far
    for heading in np.linspace(-math.pi, math.pi, 37).tolist():
        # The worst case: the projected points 2d closer than the centres, facing each other.
        xj, yj = far * -math.sin(heading), far * math.cos(heading)
        p, q, r, _ = barrier_row(0.0, 0.0, math.sin(heading), math.cos(heading), xj, yj,
                                 heading + math.pi, everywhere)
        for z1, z2 in ((sf.v_max, 0.0), (-sf.v_max, 0.0), (0.0, sf.v_max / sf.kappa),
                       (0.0, -sf.v_max / sf.kappa)):
            assert p * z1 + q * z2 <= r * (1 + 1e-9)


def _pair_run(law: LawParams, steps: int) -> float:
    """Two robots driven at each other at full speed through the filter, each with its half,
    the world's wheel step between; the closest their centres come."""
    body, sf = law.body, law.safety
    poses = [(0.0, -100.0, 0.0), (5.0, 100.0, math.pi)]
    closest = math.inf
    for _ in range(steps):
        cmds = [safety_filter(1e4, 0.0, poses[i], [poses[1 - i]], sf, body) for i in range(2)]
        poses = [wheel_step(*poses[i], *unicycle_to_wheels(cmds[i][0], cmds[i][1], body.r,
                                                           body.L), body)[:3] for i in range(2)]
        closest = min(closest, math.dist(poses[0][:2], poses[1][:2]))
    return closest


def test_head_on_pair_never_comes_closer_than_the_radius() -> None:
    law = _law()
    assert 35.0 <= _pair_run(law, 600) < 35.0 + 4 * law.safety.d + 10.0


def test_no_safety_table_is_no_filter() -> None:
    doc = _doc()
    del doc["safety"]
    assert LawParams.of(parse_config(doc)).safety == Safety.of(parse_config(doc))
    assert not LawParams.of(parse_config(doc)).safety.on
