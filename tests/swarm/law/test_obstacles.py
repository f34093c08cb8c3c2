"""The obstacle term as mathematics (the gradient of eq. (28)'s J moved to the obstacle's
surface, zero from its reach on, finite at the surface), the law untouched without obstacles,
and the paper's one-leader formation kept out of an obstacle placed across a follower's path,
by both sims to the same bit."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import pytest

from swarm.analysis.metrics import format_summary, summarize
from swarm.analysis.obstacles import clearances
from swarm.analysis.potential import J
from swarm.config.model import PotentialConfig, parse_config
from swarm.law.obstacles import obstacle_force, with_obstacles
from swarm.law.params import NO_OBSTACLES, LawParams
from swarm.sim.run import simulate

REACH, CLEARANCE, GAIN = 80.0, 5.0, 2.0


def _law(paper: dict[str, Any], obstacles: list[dict[str, Any]]) -> LawParams:
    data = {**paper, "obstacles": obstacles,
            "avoidance": {"gain": GAIN, "reach": REACH, "clearance": CLEARANCE}}
    return LawParams.of(parse_config(data))


def test_the_term_is_the_gradient_of_J_at_the_surface_distance(paper_dict: dict[str, Any]):
    """gain ∇_r J(d(r)) with J of eq. (28) for (c, r_d) = (clearance, reach): central
    differences of it equal the term, for a disc and for a wall, wherever it acts."""
    law = _law(paper_dict, [{"center": [300.0, 300.0], "radius": 20.0},
                            {"ends": [[-300.0, -100.0], [-300.0, 100.0]], "radius": 10.0}])
    o = law.obstacles
    pot = PotentialConfig(r_d=REACH, R_s=paper_dict["potential"]["R_s"], c=CLEARANCE)

    def surface(x: float, y: float, j: int) -> float:
        ax, ay, bx, by = o.ax[j], o.ay[j], o.bx[j], o.by[j]
        dx, dy = bx - ax, by - ay
        den = dx * dx + dy * dy
        s = 0.0 if den == 0 else min(max(((x - ax) * dx + (y - ay) * dy) / den, 0.0), 1.0)
        return math.hypot(x - ax - s * dx, y - ay - s * dy) - o.radius[j]

    def energy(x: float, y: float, j: int) -> float:
        return GAIN * float(J(min(surface(x, y, j), REACH), pot))  # flat from reach on

    h = 1e-6
    rng = np.random.default_rng(7)
    for j, (cx, cy) in enumerate([(300.0, 300.0), (-300.0, 0.0)]):
        tried = 0
        while tried < 60:
            x, y = cx + rng.uniform(-250.0, 250.0), cy + rng.uniform(-250.0, 250.0)
            if surface(x, y, j) < 8.0:
                continue
            tried += 1
            fx, fy, near = obstacle_force(x, y, j, o)
            gx = (energy(x + h, y, j) - energy(x - h, y, j)) / (2 * h)
            gy = (energy(x, y + h, j) - energy(x, y - h, j)) / (2 * h)
            assert near == (surface(x, y, j) < REACH)
            assert fx == pytest.approx(gx, rel=1e-5, abs=1e-7)
            assert fy == pytest.approx(gy, rel=1e-5, abs=1e-7)


def test_it_pushes_away_vanishes_at_reach_and_stays_finite(paper_dict: dict[str, Any]):
    law = _law(paper_dict, [{"center": [1000.0, 0.0], "radius": 20.0}])
    o = law.obstacles
    # -∇V points away from the obstacle (the law descends V): the term points towards it.
    fx, fy, near = obstacle_force(1050.0, 0.0, 0, o)
    assert near and fx < 0 and fy == 0.0
    # Continuous at reach: nothing beyond, almost nothing just inside.
    assert obstacle_force(1020.0 + REACH, 0.0, 0, o) == (0.0, 0.0, False)
    assert abs(obstacle_force(1020.0 + REACH - 1e-6, 0.0, 0, o)[0]) < 1e-9
    # At and inside the barrier: huge, finite, still pushing out.
    for x in (1020.0 + CLEARANCE, 1020.0, 1010.0):
        fx, _, _ = obstacle_force(x, 0.0, 0, o)
        assert math.isfinite(fx) and fx < -1.0
    assert obstacle_force(1000.0, 0.0, 0, o) == (0.0, 0.0, True)  # its core: no direction


def test_no_obstacle_in_reach_leaves_the_gradient_to_the_bit(paper_dict: dict[str, Any]):
    law = _law(paper_dict, [{"center": [1000.0, 1000.0], "radius": 20.0}])
    for g in ((-0.0, 1.5), (0.0, -0.0), (1e-300, -2.0)):
        for o in (NO_OBSTACLES, law.obstacles):
            out = with_obstacles(0.0, 0.0, *g, o)
            assert [math.copysign(1.0, v) for v in out] == [math.copysign(1.0, v) for v in g]
            assert out == g


@pytest.mark.parametrize(("robot", "at", "radius"), [(2, 20.0, 15.0), (2, 30.0, 30.0),
                                                     (3, 25.0, 30.0), (1, 20.0, 30.0)])
def test_an_obstacle_across_a_followers_path_is_never_entered(
        paper_dict: dict[str, Any], robot: int, at: float, radius: float) -> None:
    """§6.1's formation (default obstacle gains), a disc centred where robot ``robot`` was at
    t = ``at`` without it: no robot's centre enters it, and both sims agree to the bit."""
    data = copy.deepcopy(paper_dict)
    data["run"]["duration"] = 60.0
    free = simulate(parse_config(data))
    cx, cy = free.poses[round(at / data["run"]["dt"]), robot - 1, :2].tolist()
    data["obstacles"] = [{"center": [cx, cy], "radius": radius}]
    cfg = parse_config(data)
    fast, exact = simulate(cfg), simulate(cfg, exact=True)
    assert np.array_equal(fast.poses, exact.poses) and np.array_equal(fast.u, exact.u)
    assert clearances(cfg, fast.poses).min() > 0
    s = summarize(fast)
    print(format_summary(s))
    assert s.obstacles is not None and s.obstacles.contacts == 0
    assert s.min_distance > cfg.potential.c
    # The obstacle was in the way: without the term, the free run passes through it.
    assert clearances(cfg, free.poses).min() < 0
