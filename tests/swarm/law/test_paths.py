"""Leader paths as mathematics: a one-piece path is the constant leader to the bit, schedules
are exact arcs split at their ends, waypoints are reached, the lemniscate's (u, ω) is its own
derivative; and both sims track them to the same bit."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import pytest

from swarm.config.model import Config, parse_config
from swarm.config.paths import Lemniscate, figure_eight
from swarm.law.control import Reference
from swarm.law.kinematics import arc
from swarm.law.paths import courses, references
from swarm.sim.run import simulate


def _config(paper: dict[str, Any], leader: dict[str, Any], duration: float = 20.0) -> Config:
    lv = {"id": 1, "start": [0.0, 0.0, 0.0], "follower": 1, **leader}
    return parse_config({**paper, "run": {**paper["run"], "duration": duration},
                         "leaders": [lv]})


def _refs(cfg: Config, n: int) -> list[Reference]:
    return list(itertools.islice(references(courses(cfg)[0], cfg.run.dt), n))


def test_one_segment_is_the_constant_leader_to_the_bit(paper_dict: dict[str, Any]) -> None:
    const = _config(paper_dict, {"u": 15.0, "omega": -0.1})
    seg = _config(paper_dict, {"segments": [{"duration": 3.0, "u": 15.0, "omega": -0.1}]})
    a, b = _refs(const, 2001), _refs(seg, 2001)
    assert a == b  # the last segment held after its end: the same floats
    x, y, th = 0.0, 0.0, 0.0  # today's arithmetic: arc(..., dt) tick after tick
    for r in a[:2000]:
        assert (r.x, r.y, r.theta, r.u, r.omega) == (x, y, th, 15.0, -0.1)
        x, y, th = arc(x, y, th, 15.0, -0.1, 0.01)


def test_a_schedule_is_exact_arcs_split_at_each_end(paper_dict: dict[str, Any]) -> None:
    """Ends off the tick grid (0.005 s into a tick): the pose is the arcs' composition."""
    segs = [{"duration": 1.005, "u": 20.0, "omega": 0.0},
            {"duration": 2.0, "u": 10.0, "omega": 0.3}]
    cfg = _config(paper_dict, {"segments": segs})
    refs = _refs(cfg, 401)
    assert (refs[100].u, refs[100].omega) == (20.0, 0.0)  # t = 1.00 < 1.005
    assert (refs[101].u, refs[101].omega) == (10.0, 0.3)
    assert (refs[400].u, refs[400].omega) == (10.0, 0.3)  # held after the schedule's end
    # Closed form: 20.105 cm straight along +y, then the circle of radius u/ω.
    x1, y1, th1 = 0.0, 20.0 * 1.005, 0.0
    for k in (101, 250, 300, 400):
        x, y, th = arc(x1, y1, th1, 10.0, 0.3, k * 0.01 - 1.005)
        assert refs[k].x == pytest.approx(x, abs=1e-9)
        assert refs[k].y == pytest.approx(y, abs=1e-9)
        assert refs[k].theta == pytest.approx(th, abs=1e-12)


@pytest.mark.parametrize("after", ["stop", "loop"])
def test_waypoints_are_reached_in_order(paper_dict: dict[str, Any], after: str) -> None:
    pts = [[0.0, 100.0], [100.0, 100.0], [100.0, 0.0]]
    wp = {"points": pts, "speed": 20.0, "dwell": 1.0, "after": after}
    cfg = _config(paper_dict, {"waypoints": wp}, duration=80.0)
    refs = _refs(cfg, cfg.steps + 1)
    xy = np.array([(r.x, r.y) for r in refs])
    visits = [int(np.argmin(np.hypot(*(xy - p).T))) for p in pts]
    for p, k in zip(pts, visits, strict=True):
        assert math.dist((refs[k].x, refs[k].y), p) < 1e-9
        assert (refs[k + 50].u, refs[k + 50].omega) == (0.0, 0.0)  # dwelling there
    assert visits == sorted(visits)
    speeds = {r.u for r in refs}
    assert speeds <= {0.0, 20.0}
    rate = cfg.robot.wheel_radius * cfg.robot.max_wheel_speed / cfg.robot.axle_length
    assert {abs(r.omega) for r in refs} <= {0.0, rate}
    last = refs[-1]
    if after == "stop":
        assert math.dist((last.x, last.y), pts[-1]) < 1e-9 and last.u == 0.0
    else:  # back at the first point and round again: its second visit
        again = [k for k in range(visits[-1], len(refs))
                 if math.dist((refs[k].x, refs[k].y), pts[0]) < 1e-9]
        assert again, "the loop never came back to its first point"


def test_lemniscate_velocities_are_its_derivative() -> None:
    """u R(θ) = dp/dt and ω = dθ/dt (central differences); θ continuous; one lap closes."""
    lem, start = Lemniscate(a=150.0, period=60.0), (20.0, -30.0, 0.7)
    x0, y0, th0, _, _ = figure_eight(lem, start, 0.0)
    assert (x0, y0) == pytest.approx(start[:2], abs=1e-12) and th0 == pytest.approx(0.7)
    h = 1e-5
    prev = th0
    for t in np.linspace(0.0, 60.0, 601):
        th, u, w = figure_eight(lem, start, float(t))[2:]
        xa, ya, tha, _, _ = figure_eight(lem, start, float(t) - h)
        xb, yb, thb, _, _ = figure_eight(lem, start, float(t) + h)
        vx, vy = (xb - xa) / (2 * h), (yb - ya) / (2 * h)
        assert vx == pytest.approx(-u * math.sin(th), abs=1e-5)
        assert vy == pytest.approx(u * math.cos(th), abs=1e-5)
        assert (thb - tha) / (2 * h) == pytest.approx(w, abs=1e-6)
        assert abs(th - prev) < 0.2  # no jump of 2π anywhere on the lap
        prev = th
    x1, y1, th1, _, _ = figure_eight(lem, start, 60.0)
    assert (x1, y1, th1) == pytest.approx((x0, y0, th0), abs=1e-9)


@pytest.mark.parametrize("leader", [
    {"segments": [{"duration": 2.005, "u": 20.0, "omega": 0.0},
                  {"duration": 3.0, "u": 10.0, "omega": 0.4}]},
    {"waypoints": {"points": [[50.0, 60.0], [-40.0, 80.0]], "speed": 25.0, "after": "loop"}},
    {"lemniscate": {"a": 120.0, "period": 30.0}},
], ids=["segments", "waypoints", "lemniscate"])
def test_both_sims_track_a_path_to_the_bit(paper_dict: dict[str, Any],
                                           leader: dict[str, Any]) -> None:
    cfg = _config(paper_dict, leader, duration=8.0)
    fast, exact = simulate(cfg), simulate(cfg, exact=True)
    for name in ("poses", "leaders", "u", "omega"):
        assert np.array_equal(getattr(fast, name), getattr(exact, name)), name
    refs = _refs(cfg, cfg.steps + 1)
    assert np.array_equal(fast.leaders[:, 0], [(r.x, r.y, r.theta) for r in refs])
