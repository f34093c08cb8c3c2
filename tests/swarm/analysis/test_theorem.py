"""Theorem 1's predicted trends, measured on the paper's configs (swarm.analysis.residuals): each
residual falls as its gain rises and grows with the leaders' velocities."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import pytest

from swarm.analysis.metrics import format_summary, summarize
from swarm.analysis.residuals import Residuals, largest_gradients, residuals
from swarm.config.model import load_config, parse_config
from swarm.law.gradient import gradient
from swarm.law.params import Field
from swarm.sim.run import simulate

from ...conftest import ROOT

PAPER = ["one_leader", "two_leaders"]


def _measure(name: str, table: str, key: str, value: float) -> Residuals:
    data: dict[str, Any] = load_config(ROOT / "configs" / f"{name}.toml").model_dump(mode="json")
    data["run"]["duration"] = 60.0
    for row in data[table] if table == "leaders" else [data[table]]:
        row[key] = value
    return residuals(simulate(parse_config(data)))


def _series(name: str, table: str, key: str, values: list[float], figure: str) -> list[float]:
    out = [getattr(_measure(name, table, key, v), figure) for v in values]
    assert all(x is not None for x in out)
    return out


@pytest.mark.parametrize("name", PAPER)
def test_the_formation_residual_falls_as_k_g_rises(name: str) -> None:
    k_g = load_config(ROOT / "configs" / f"{name}.toml").formation.k_g
    g = _series(name, "formation", "k_g", [k_g / 4, k_g, 4 * k_g], "gradient")
    assert g[0] > g[1] > g[2]
    assert g[2] < 0.5 * g[1] < 0.25 * g[0]  # close to 1 / k_g: each x4 at least halves it


@pytest.mark.parametrize("name", PAPER)
def test_the_along_track_residual_falls_as_k_1_rises(name: str) -> None:
    e1 = _series(name, "tracking", "k1", [0.4, 1.5, 6.0], "e1")
    assert e1[0] > 2 * e1[1] and e1[1] > 2 * e1[2]  # each x4 of k_1 more than halves it


@pytest.mark.parametrize("name", PAPER)
def test_the_heading_residual_falls_as_k_3_rises(name: str) -> None:
    e3 = _series(name, "tracking", "k3", [0.25, 1.0, 4.0], "e3")
    assert e3[0] > e3[1] > e3[2]


@pytest.mark.parametrize("name", PAPER)
def test_the_heading_residual_grows_with_the_leaders_turn_rate(name: str) -> None:
    e3 = _series(name, "leaders", "omega", [-0.025, -0.1, -0.2], "e3")
    assert e3[0] < e3[1] < e3[2] and e3[0] < 0.5 * e3[2]


def test_the_residuals_scale_with_the_leaders_speed() -> None:
    """One leader: doubling u_rlv, the perturbation of (26)-(27), about doubles ‖∇V‖ and e_1."""
    g = _series("one_leader", "leaders", "u", [7.5, 15.0, 30.0], "gradient")
    e1 = _series("one_leader", "leaders", "u", [7.5, 15.0, 30.0], "e1")
    for s in (g, e1):
        assert all(1.5 < b / a < 3.0 for a, b in itertools.pairwise(s)), s


def test_the_summary_prints_the_residuals() -> None:
    cfg = load_config(ROOT / "configs" / "two_leaders.toml")
    text = format_summary(summarize(simulate(cfg.model_copy(update={
        "run": cfg.run.model_copy(update={"duration": 20.0})}))))
    assert "Theorem 1 residuals (max over last quarter): |grad V| " in text
    assert "|e_1| " in text and "|e_3| " in text


def test_the_gradient_residual_is_the_agents_gradient() -> None:
    """largest_gradients (array terms, pairs from a Verlet list) against the law's own
    per-robot sum (swarm.law.gradient.gradient, as an agent computes it), tick by tick, over 30
    robots drifting so that pairs enter and leave R_s, with a coincident pair at one tick and
    a pair inside the barrier at another: equal within the rounding of the two sums."""
    pot = load_config(ROOT / "configs" / "two_leaders.toml").potential
    rng = np.random.default_rng(3)
    grid = np.stack(np.meshgrid(np.arange(6), np.arange(5)), axis=-1).reshape(30, 2)
    poses = np.zeros((40, 30, 3))
    poses[:, :, :2] = 0.8 * pot.R_s * grid + rng.normal(0, 0.03 * pot.R_s,
                                                        (40, 30, 2)).cumsum(axis=0)
    poses[5, 1, :2] = poses[5, 0, :2]  # coincident: no direction, adds nothing
    poses[7, 3, :2] = poses[7, 2, :2] + [0.5 * pot.c, 0.0]  # inside the barrier
    expected = []
    for xy in poses[:, :, :2].tolist():
        norms = [math.hypot(g.gx, g.gy) for g in (
            gradient(x, y, xy[:i] + xy[i + 1:], Field.of(pot)) for i, (x, y) in enumerate(xy))]
        expected.append(max(norms))
    np.testing.assert_allclose(largest_gradients(poses, pot), expected, rtol=1e-12, atol=0)
    # The scenario is what it says: pairs crossing R_s, the barrier at tick 7 only.
    d = np.hypot(*(poses[:, :, None, :2] - poses[:, None, :, :2]).transpose(3, 0, 1, 2))
    off = ~np.eye(30, dtype=bool)
    inside = (d < pot.R_s) & off
    assert (inside.any(axis=0) & ~inside.all(axis=0)).sum() >= 20  # entered or left
    close = ((d <= pot.c) & off & (d > 0)).any(axis=(1, 2))
    assert close.nonzero()[0].tolist() == [7]
