"""The trajectory file: write, read back, compare."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from swarm.analysis.metrics import summarize
from swarm.config.model import load_config
from swarm.sim.run import simulate
from swarm.sim.trajectory import Trajectory

ARRAYS = ["t", "robot_ids", "poses", "u", "omega", "leader_ids", "followers", "leaders"]


@pytest.fixture(scope="module")
def traj(configs_dir) -> Trajectory:
    cfg = load_config(configs_dir / "two_leaders.toml")
    short = cfg.model_copy(update={"run": cfg.run.model_copy(update={"duration": 3.0})})
    return simulate(short)


def test_save_load_round_trip(traj: Trajectory, tmp_path) -> None:
    path = tmp_path / "run.npz"
    traj.save(path)
    back = Trajectory.load(path)
    for name in ARRAYS:
        a, b = getattr(traj, name), getattr(back, name)
        assert a.dtype == b.dtype and a.shape == b.shape, name
        np.testing.assert_array_equal(b, a, err_msg=name)
    assert back.config == traj.config
    assert dataclasses.asdict(summarize(back)) == dataclasses.asdict(summarize(traj))


def test_file_is_plain_numpy(traj: Trajectory, tmp_path) -> None:
    """Anyone can open it with numpy.load, without pickle, and read the documented arrays."""
    path = tmp_path / "run.npz"
    traj.save(path)
    with np.load(path, allow_pickle=False) as z:
        assert sorted(z.files) == sorted([*ARRAYS, "config_json", "overrides", "theta"])
        assert z["overrides"].tolist() == [] and "theta = 0 points along +y" in str(z["theta"])
        k, n, m = len(traj.t) - 1, len(traj.robot_ids), len(traj.leader_ids)
        assert z["poses"].shape == (k + 1, n, 3)
        assert z["u"].shape == z["omega"].shape == (k, n)
        assert z["leaders"].shape == (k + 1, m, 3)
        assert '"r_d":80.0' in str(z["config_json"])
