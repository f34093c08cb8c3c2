"""The safety filter in whole runs (issue 34, item 4): no pair closer than its radius on the
paper configs, swarm50 and a head-on crossing that collides without it; the paper's §6
results untouched when nothing comes close; the fast sim equal to the per-robot path to the
bit with the filter intervening (a lockstep run equals the per-robot path:
tests/integration/test_safety_lockstep.py)."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarm.analysis.metrics import format_summary, summarize
from swarm.analysis.obstacles import clearances
from swarm.config.model import Config, parse_config
from swarm.law.safety import INTERVENED, STOPPED
from swarm.sim.run import simulate

CONFIGS = Path(__file__).parents[3] / "configs"
RADIUS = 35.0  # c of every config here: the filter keeps what the paper calls a collision away


def _config(name: str, *, safety: dict[str, Any] | None, duration: float | None = None
            ) -> Config:
    doc = tomllib.loads((CONFIGS / f"{name}.toml").read_text())
    doc.pop("safety", None)
    if safety is not None:
        doc["safety"] = safety
    if duration is not None:
        doc["run"]["duration"] = duration
    return parse_config(doc)


def test_head_on_collides_without_the_filter_and_keeps_the_radius_with_it() -> None:
    off = summarize(simulate(_config("head_on", safety=None)))
    assert off.min_distance <= off.c  # a collision by the paper's measure
    traj = simulate(_config("head_on", safety={"radius": RADIUS}))
    on = summarize(traj)
    assert on.min_distance >= RADIUS
    assert on.safety is not None and on.safety.intervened > 0 and on.safety.stopped == 0
    assert traj.safety is not None and (traj.safety >= INTERVENED).any(axis=0).all()
    text = format_summary(on)
    assert f"closest approach {on.min_distance:.2f} vs safety radius 35: ok" in text
    assert f"safety filter: {on.safety.intervened} commands changed (0 stops)" in text


def test_the_shipped_head_on_config_has_the_filter() -> None:
    assert _config("head_on", safety={"radius": RADIUS}) == parse_config(
        tomllib.loads((CONFIGS / "head_on.toml").read_text()))


@pytest.mark.parametrize("name", ["one_leader", "two_leaders"])
def test_paper_runs_keep_the_radius_and_their_results(name: str) -> None:
    """Nothing comes near in §6's runs: the filter never acts, and every pose of the run is
    the one without it (so every figure of the summary too)."""
    off = simulate(_config(name, safety=None))
    on = simulate(_config(name, safety={"radius": RADIUS}))
    s = summarize(on)
    assert s.min_distance >= RADIUS
    assert s.safety is not None and s.safety.intervened == 0
    np.testing.assert_array_equal(on.poses, off.poses)
    np.testing.assert_array_equal(on.u, off.u)


def test_swarm50_keeps_the_radius() -> None:
    traj = simulate(_config("swarm50", safety={"radius": RADIUS}))
    s = summarize(traj)
    assert s.min_distance >= RADIUS
    assert s.safety is not None and s.safety.stopped == 0


def test_an_obstacle_in_a_robots_way_is_kept_out_by_the_filter_alone() -> None:
    """configs/obstacle_safety.toml: §6.1's formation, a disc on robot 3's path, the law's
    obstacle term all but off. Without ``[safety]`` robot 3 drives in; with it no centre
    comes closer than the radius to the disc's surface and no robot is stopped (the fast sim
    equals the per-robot path: :func:`test_fast_equals_exact_with_the_filter_acting`)."""
    off = simulate(_config("obstacle_safety", safety=None))
    assert clearances(off.config, off.poses).min() < 0.0
    assert (s_off := summarize(off)).obstacles is not None and s_off.obstacles.contacts > 0
    cfg = _config("obstacle_safety", safety={"radius": RADIUS})
    assert cfg == parse_config(tomllib.loads((CONFIGS / "obstacle_safety.toml").read_text()))
    fast = simulate(cfg)
    near = clearances(cfg, fast.poses)
    assert RADIUS <= near.min() < RADIUS + 2 * 4.0  # it came to the margin and kept it
    s = summarize(fast)
    print(format_summary(s))
    assert s.obstacles is not None and s.obstacles.contacts == 0
    assert s.safety is not None and s.safety.intervened > 100 and s.safety.stopped == 0
    assert s.min_distance >= RADIUS


def _boxed_in() -> Config:
    """Robot 1 with a neighbour 40 away on each side, all inside the projected points' safety
    distance (35 + 2 x 4): no command moves robot 1 away from all four fast enough, so it is
    stopped until the formation has pushed them out."""
    doc = tomllib.loads((CONFIGS / "one_leader.toml").read_text())
    doc["leaders"] = []
    doc["robots"] = [{"id": i + 1, "start": list(start)} for i, start in enumerate(
        [(0.0, 0.0, 0.3), (40.0, 0.0, math.pi / 2), (-40.0, 0.0, -math.pi / 2),
         (0.0, 40.0, math.pi), (0.0, -40.0, 0.0)])]
    doc["run"]["duration"] = 5.0
    doc["safety"] = {"radius": RADIUS}
    return parse_config(doc)


def test_a_boxed_in_robot_is_stopped_and_counted() -> None:
    traj = simulate(_boxed_in())
    s = summarize(traj)
    assert s.safety is not None and traj.safety is not None
    # Robot 1 (row 0) at tick 0: stopped; its neighbours each have a way out.
    assert traj.safety[0, 0] == STOPPED and not (traj.safety[:, 1:] == STOPPED).any()
    assert traj.u[0, 0] == 0.0 and traj.omega[0, 0] == 0.0
    assert s.safety.per_robot[0] == (1, int((traj.safety[:, 0] >= INTERVENED).sum()),
                                     int((traj.safety[:, 0] == STOPPED).sum()))
    assert s.safety.stopped > 0 and s.min_distance >= RADIUS


@pytest.mark.exactness
@pytest.mark.parametrize("case", ["head_on", "swarm12", "boxed_in", "obstacle_safety"])
def test_fast_equals_exact_with_the_filter_acting(case: str) -> None:
    cfg = {
        "head_on": lambda: _config("head_on", safety={"radius": RADIUS}),
        # Gain 2: the filter brakes from far off, so many robots are filtered at once.
        "swarm12": lambda: _config("swarm12", safety={"radius": RADIUS, "gain": 2.0},
                                   duration=20.0),
        "boxed_in": _boxed_in,  # rows with h < 0, and stops
        "obstacle_safety": lambda: _config("obstacle_safety", safety={"radius": RADIUS}),
    }[case]()
    fast, exact = simulate(cfg), simulate(cfg, exact=True)
    assert exact.safety is not None and (exact.safety >= INTERVENED).sum() > 10
    for field in ("poses", "u", "omega", "leaders", "safety"):
        np.testing.assert_array_equal(getattr(fast, field), getattr(exact, field), field)
