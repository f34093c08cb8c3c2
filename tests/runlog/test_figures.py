"""The figures' numbers are the trajectory's: what each artist draws is the run's values times
the unit's factor; snapshots point along eq. (1)'s heading; nothing touches the backend."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon

from runlog.figures import (
    FigureError,
    all_figures,
    bonded_pairs,
    distance_figure,
    potential_figure,
    tracking_figure,
    trajectory_figure,
    unit_factor,
)
from runlog.plot import write_figures
from swarm.analysis.potential import total_potential
from swarm.config.model import parse_config
from swarm.sim.run import simulate
from swarm.sim.trajectory import Trajectory

from .conftest import CONFIGS, Scenario

UNITS = {"m": 0.01, "cm": 1.0, "mm": 10.0, "in": 1 / 2.54}


def _lines(fig, gid: str) -> list[Line2D]:
    return [ln for ln in fig.axes[0].get_lines() if ln.get_gid() == gid]


@pytest.fixture(scope="module")
def swarm8() -> Trajectory:
    """Eight robots of configs/swarm12.toml for 20 s: more pairs than bonds."""
    doc = tomllib.loads((CONFIGS / "swarm12.toml").read_text())
    doc["robots"] = doc["robots"][:8]
    doc["run"]["duration"] = 20.0
    return simulate(parse_config(doc))


@pytest.mark.parametrize("unit", list(UNITS))
def test_a_unit_converts_the_values_not_only_the_labels(scenario: Scenario, unit: str):
    traj, f = scenario.traj, UNITS[unit]
    assert unit_factor(traj, unit) == pytest.approx(f, rel=1e-12)
    fig = trajectory_figure(traj, unit=unit)
    for col, rid in enumerate(traj.robot_ids.tolist()):
        (line,) = _lines(fig, f"robot {rid}")
        np.testing.assert_allclose(line.get_xdata(), f * traj.poses[:, col, 0], rtol=1e-12)
        np.testing.assert_allclose(line.get_ydata(), f * traj.poses[:, col, 1], rtol=1e-12)
    assert fig.axes[0].get_xlabel() == f"x ({unit})"

    fig = distance_figure(traj, unit=unit)
    pot = traj.config.potential
    (r_d,) = _lines(fig, "r_d")
    assert r_d.get_ydata()[0] == pytest.approx(f * pot.r_d)
    assert f"r_d = {f * pot.r_d:g} {unit}" == r_d.get_label()
    (c,) = _lines(fig, "c")
    assert c.get_ydata()[0] == pytest.approx(f * pot.c)
    ids = traj.robot_ids.tolist()
    for a, b in bonded_pairs(traj):
        (line,) = _lines(fig, f"pair {ids[a]}–{ids[b]}")
        d = np.linalg.norm(traj.poses[:, a, :2] - traj.poses[:, b, :2], axis=-1)
        np.testing.assert_allclose(line.get_ydata(), f * d, rtol=1e-12)
        np.testing.assert_array_equal(line.get_xdata(), traj.t)

    fig = tracking_figure(traj, unit=unit)
    for m, lid in enumerate(traj.leader_ids.tolist()):
        (line,) = _lines(fig, f"leader {lid}")
        col = ids.index(int(traj.followers[m]))
        e = np.linalg.norm(traj.leaders[:, m, :2] - traj.poses[:, col, :2], axis=-1)
        np.testing.assert_allclose(line.get_ydata(), f * e, rtol=1e-12)
    assert fig.axes[0].get_ylabel() == f"|E_p| ({unit})"


def test_an_unknown_unit_is_refused(scenario: Scenario):
    with pytest.raises(FigureError, match="'banana': not a length unit"):
        distance_figure(scenario.traj, unit="banana")


def test_the_potential_is_eq_3_and_says_its_lengths_unit(scenario: Scenario):
    traj = scenario.traj
    fig = potential_figure(traj)
    (line,) = _lines(fig, "V")
    v = [total_potential(p[:, :2], traj.config.potential) for p in traj.poses]
    np.testing.assert_allclose(line.get_ydata(), v, rtol=1e-12)
    assert fig.axes[0].get_ylabel() == "V, eq. (3) (lengths in cm)"


def test_bonded_pairs_only_by_default_each_labelled(swarm8: Trajectory):
    bonded = bonded_pairs(swarm8)
    assert 0 < len(bonded) < 28
    fig = distance_figure(swarm8)
    drawn = [ln for ln in fig.axes[0].get_lines() if str(ln.get_gid()).startswith("pair ")]
    assert len(drawn) == len(bonded)
    ids = swarm8.robot_ids.tolist()
    names = {f"{ids[a]}–{ids[b]}" for a, b in bonded}
    labels = {t.get_text() for t in fig.axes[0].texts} | {
        ln.get_label() for ln in drawn}
    assert all(any(n in lab or lab == f"‖r_{n.split('–')[0]} − r_{n.split('–')[1]}‖"
                   for lab in labels) for n in names)
    everything = distance_figure(swarm8, pairs="all")
    assert sum(str(ln.get_gid()).startswith("pair ")
               for ln in everything.axes[0].get_lines()) == 28


def test_snapshots_are_triangles_along_the_heading_with_the_bonds(scenario: Scenario):
    traj = scenario.traj
    times = [0.0, 0.7, 1.5]
    fig = trajectory_figure(traj, snapshots=times)
    robots = [p for p in fig.axes[0].patches if isinstance(p, Polygon) and p.get_gid() == "robot"]
    assert len(robots) == len(times) * len(traj.robot_ids)
    for s, t in enumerate(times):
        k = int(np.argmin(np.abs(traj.t - t)))
        for col in range(len(traj.robot_ids)):
            xy = robots[s * len(traj.robot_ids) + col].get_xy()[:3]
            x, y, theta = traj.poses[k, col]
            apex = xy[0] - np.array([x, y])
            # eq. (1): the heading is [-sin θ, cos θ]; θ = 0 points along +y
            heading = np.array([-np.sin(theta), np.cos(theta)])
            np.testing.assert_allclose(apex / np.linalg.norm(apex), heading, atol=1e-12)
    links = _lines(fig, "link")
    assert len(links) == sum(len(bonded_pairs(traj, int(np.argmin(np.abs(traj.t - t)))))
                             for t in times)
    assert len(_lines(fig, "leader")) == len(times) * len(traj.leader_ids)
    with pytest.raises(FigureError, match="outside the run"):
        trajectory_figure(traj, snapshots=[99.0])


def test_two_runs_are_overlaid(scenario: Scenario):
    a = scenario.traj
    b = simulate(scenario.cfg, exact=True)
    fig = distance_figure([a, b], labels=["sim", "sim --exact"])
    pairs = [ln for ln in fig.axes[0].get_lines() if str(ln.get_gid()).startswith("pair ")]
    assert [ln.get_linestyle() for ln in pairs] == ["-"] * 3 + ["--"] * 3
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "sim" in legend and "sim --exact" in legend
    assert set(all_figures([a, b])) == {"trajectories", "distances", "potential", "tracking",
                                        "orientation"}


@pytest.mark.parametrize(("fmt", "magic"), [("png", b"\x89PNG"), ("pdf", b"%PDF"),
                                             ("svg", b"<?xml")])
def test_every_format(scenario: Scenario, tmp_path: Path, fmt: str, magic: bytes):
    (path,) = write_figures({"distances": distance_figure(scenario.traj, size="column")},
                            tmp_path, fmt=fmt)
    assert path == tmp_path / f"distances.{fmt}"
    assert path.read_bytes().startswith(magic)


def test_the_callers_backend_is_kept(scenario: Scenario, tmp_path: Path):
    """An inline notebook's backend survives importing and using the figures."""
    scenario.traj.save(tmp_path / "t.npz")
    code = ("import matplotlib; before = matplotlib.get_backend()\n"
            "from runlog.figures import all_figures; from runlog.plot import load_run\n"
            f"figs = all_figures(load_run({str(tmp_path / 't.npz')!r}).trajectory)\n"
            "assert matplotlib.get_backend() == before == 'pdf', matplotlib.get_backend()\n"
            "print(sorted(figs))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, "MPLBACKEND": "pdf"}, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "trajectories" in done.stdout
