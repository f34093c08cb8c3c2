"""The shipped example controllers do what their docstrings claim, in ``swarm sim``."""

from __future__ import annotations

import math

import numpy as np

from swarm.config.model import load_config
from swarm.sim.run import simulate
from tests.conftest import CONFIGS


def _spread(xy: np.ndarray) -> float:
    """The largest distance of a robot from the robots' centroid."""
    return float(np.max(np.linalg.norm(xy - xy.mean(axis=0), axis=1)))


def test_rendezvous_brings_the_robots_together():
    """Consensus (Olfati-Saber & Murray 2004): from a spread of 150 cm and more, every robot
    ends within 2 cm of the centroid, and the spread never grows much on the way (each robot
    heads into the group's convex hull)."""
    cfg = load_config(CONFIGS / "rendezvous.toml")
    traj = simulate(cfg)
    spread = [_spread(q[:, :2]) for q in traj.poses[::100]]
    assert spread[0] > 150.0
    assert spread[-1] < 2.0
    assert max(spread) < spread[0] * 1.05


def test_distance_formation_settles_at_the_bond_lengths():
    """Krick, Broucke & Francis (2009): every bonded pair's distance ends within 0.5 cm of its
    d_ij, from errors of tens of cm, and no two robots come within c."""
    cfg = load_config(CONFIGS / "distance_formation.toml")
    assert cfg.controller is not None
    bonds = cfg.controller.params["bonds"]
    traj = simulate(cfg)
    ids = list(cfg.robot_ids)

    def errors(k: int) -> list[float]:
        q = traj.poses[k]
        return [abs(math.dist(q[ids.index(i), :2], q[ids.index(j), :2]) - d)
                for i, j, d in bonds]

    assert max(errors(0)) > 20.0
    assert max(errors(len(traj.t) - 1)) < 0.5
    xy = traj.poses[:, :, :2]
    gaps = [math.dist(xy[k, a], xy[k, b]) for k in range(0, len(traj.t), 10)
            for a in range(len(ids)) for b in range(a)]
    assert min(gaps) > cfg.potential.c



def test_the_controllers_page_example_runs_as_written(tmp_path):
    """docs/controllers.md's first law and config table, as a user copies them: checked,
    simulated, the robots brought closer together."""
    import re

    from swarm.config.model import read_config
    from swarm.law.controller import load_controller

    page = (CONFIGS.parent / "docs" / "controllers.md").read_text(encoding="utf-8")
    (tmp_path / "my_law.py").write_text(re.findall(r"```python\n(.*?)```", page, re.S)[0])
    table = re.findall(r"```toml\n(.*?)```", page, re.S)[0]
    text = (CONFIGS / "one_leader.toml").read_text().replace("[[leaders]]", "[[unused]]")
    text = text[:text.index("[[unused]]")].replace("duration = 120.0", "duration = 30.0")
    (tmp_path / "my.toml").write_text(text + "\n" + table)
    cfg, _ = read_config(tmp_path / "my.toml")
    c = load_controller(cfg.controller)
    assert c is not None and dict(c.params) == {"gain": 0.3, "turn_gain": 2.0}
    traj = simulate(cfg)
    assert _spread(traj.poses[-1, :, :2]) < 0.5 * _spread(traj.poses[0, :, :2])


def test_the_shipped_policy_holds_the_formation_behind_its_leader():
    """configs/policy.toml's trained MLP (examples/train_policy.py, docs/learning.md): over
    the second half of its 30 s, every pair of the three robots stays within r_d ± band
    (80 ± 20 cm), robot 1 within 30 cm of its virtual leader, and no two come within c."""
    from swarm.analysis.metrics import tracking_errors

    cfg = load_config(CONFIGS / "policy.toml")
    traj = simulate(cfg)
    half = len(traj.t) // 2
    xy = traj.poses[:, :, :2]
    d = np.linalg.norm(xy[:, :, None, :] - xy[:, None, :, :], axis=-1)
    pairs = d[:, [0, 0, 1], [1, 2, 2]]
    p = cfg.potential
    assert np.abs(pairs[half:] - p.r_d).max() < p.band
    assert pairs.min() > p.c
    (_, follower, err), = tracking_errors(traj)
    assert follower == 1 and err[len(err) // 2:].max() < 30.0
    assert err[0] < 1.0 and traj.poses[-1, 0, 1] > 200.0  # it went with the leader
