"""The example scenarios from their config files, closed loop (``swarm sim``): each prints the
paper's summary figures and is held to what docs/scenarios.md says of it."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from swarm.analysis.metrics import Summary, format_summary, summarize
from swarm.analysis.obstacles import clearances
from swarm.config.model import config_warnings, load_config
from swarm.sim.run import simulate
from swarm.sim.trajectory import Trajectory


def _run(configs_dir: Path, name: str) -> tuple[Trajectory, Summary]:
    cfg = load_config(configs_dir / name)
    traj = simulate(cfg)
    s = summarize(traj)
    print(f"{name}:\n{format_summary(s)}")
    return traj, s


def _out_of_band(traj: Trajectory) -> np.ndarray:
    """Per tick: some pair of the three robots is outside r_d ± band."""
    pot = traj.config.potential
    d = np.array([np.hypot(*(traj.poses[:, a, :2] - traj.poses[:, b, :2]).T)
                  for a, b in itertools.combinations(range(3), 2)])
    return (np.abs(d - pot.r_d) > pot.band_halfwidth).any(axis=0)


def test_the_six_two_formation_on_a_lemniscate_keeps_its_orientation(configs_dir: Path):
    traj, s = _run(configs_dir, "lemniscate.toml")
    assert config_warnings(traj.config) == []  # §6.2's condition holds: equal paths, r_d apart
    assert s.settle_time is not None and s.settle_time < 5.0
    assert s.tail_band is not None and s.tail_band[0] > 70 and s.tail_band[1] < 95
    assert s.min_distance > s.c
    assert s.orientation_error is not None and s.orientation_error[1] < math.radians(12)
    assert all(worst < 15.0 for _, _, _, worst in s.tracking)


def test_a_patrol_passes_the_gap_without_contact_and_reforms(configs_dir: Path):
    traj, s = _run(configs_dir, "patrol_gap.toml")
    assert s.obstacles is not None and s.obstacles.contacts == 0
    assert clearances(traj.config, traj.poses).min() > 40.0
    # Squeezed between the posts (the pair behind stretches out of the band), re-formed after.
    out = _out_of_band(traj)
    t = traj.t
    assert out[(t > 28) & (t < 38)].any()
    assert not out[(t > 42) & (t < 90)].any()
    assert s.settle_time is not None and s.min_distance > s.c


def test_a_schedule_turns_the_formation_mid_run(configs_dir: Path):
    traj, s = _run(configs_dir, "schedule_turn.toml")
    assert s.settle_time is not None and s.settle_time < 5.0 and s.min_distance > s.c
    # The same triangle behind the leader before the turn (along +y) and after it (along -x):
    # robot 2 behind on its right, robot 3 behind on its left.
    for at, heading in ((28.0, 0.0), (74.0, math.pi / 2)):
        k = round(at / traj.config.run.dt)
        lth = traj.leaders[k, 0, 2]
        assert math.remainder(lth - heading, math.tau) == pytest.approx(0.0, abs=1e-9)
        ahead = np.array([-math.sin(lth), math.cos(lth)])
        right = np.array([math.cos(lth), math.sin(lth)])
        for row, side in ((1, 1.0), (2, -1.0)):
            rel = traj.poses[k, row, :2] - traj.poses[k, 0, :2]
            assert -85 < rel @ ahead < -65 and 30 < side * (rel @ right) < 50
        spread = [math.remainder(th - lth, math.tau) for th in traj.poses[k, :, 2]]
        assert max(map(abs, spread)) < 0.1
