"""The paper's two experiments (§6.1, §6.2) from the real config files, closed loop.

Theorem 1 promises a residual set around the minimum of (3) and bounded tracking errors,
and, with two leaders, the formation's orientation up to a residual error. The figures are
read from swarm.analysis.metrics.summarize and re-derived here from the poses.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm.analysis.metrics import Summary, summarize
from swarm.config.model import load_config
from swarm.sim.run import simulate
from swarm.sim.trajectory import Trajectory

MAX_SETTLE = 10.0  # s; both settle in under 3 s
MAX_ORIENTATION = math.radians(15)


@pytest.fixture(scope="module", params=["one_leader", "two_leaders"])
def paper_run(request: pytest.FixtureRequest, configs_dir) -> tuple[Trajectory, Summary]:
    traj = simulate(load_config(configs_dir / f"{request.param}.toml"))
    return traj, summarize(traj)


def _pair_distances(traj: Trajectory) -> np.ndarray:
    p = traj.poses[..., :2]
    return np.stack([np.hypot(*(p[:, a] - p[:, b]).T) for a, b in ((0, 1), (0, 2), (1, 2))],
                    axis=1)


def test_settles_into_the_band_around_r_d(paper_run) -> None:
    traj, s = paper_run
    pot = traj.config.potential
    assert s.r_d == pot.r_d == 80.0 and s.band == 20.0
    assert len(s.pairs) == 3  # the triangle: every pair is bonded
    for _, _, d in s.pairs:
        assert abs(d - pot.r_d) <= s.band
    assert s.settle_time is not None and s.settle_time <= MAX_SETTLE
    d = _pair_distances(traj)
    after = traj.t >= s.settle_time
    assert (np.abs(d[after] - pot.r_d) <= s.band).all()
    # Settled, not merely passing through: the last quarter barely moves.
    tail = d[-len(d) // 4 :]
    assert np.ptp(tail, axis=0).max() < s.band


def test_never_closer_than_c(paper_run) -> None:
    traj, s = paper_run
    d = _pair_distances(traj)
    assert s.min_distance == pytest.approx(d.min(), rel=1e-12)
    assert s.min_distance > traj.config.potential.c


def test_followers_track_their_leaders(paper_run) -> None:
    traj, s = paper_run
    r_d = traj.config.potential.r_d
    assert len(s.tracking) == len(traj.config.leaders)
    for m, (_, fid, final, worst) in enumerate(s.tracking):
        row = traj.robot_ids.tolist().index(fid)
        e = np.hypot(*(traj.leaders[:, m, :2] - traj.poses[:, row, :2]).T)
        assert final == pytest.approx(e[-1], rel=1e-12)
        assert worst == pytest.approx(e[-len(e) // 4 :].max(), rel=1e-12)
        assert worst < r_d / 2
        # Bounded while the leader goes round its circle (radius 150 cm) almost twice.
        path = np.hypot(*np.diff(traj.leaders[:, m, :2], axis=0).T).sum()
        assert path > 20 * r_d


def test_two_leaders_keep_the_orientation(paper_run) -> None:
    traj, s = paper_run
    if len(traj.config.leaders) < 2:
        assert s.orientation_error is None
        return
    final, worst = s.orientation_error
    p, lv = traj.poses[..., :2], traj.leaders[..., :2]
    base = p[:, 1] - p[:, 0]
    ref = lv[:, 1] - lv[:, 0]
    err = np.abs(np.angle((base[:, 0] + 1j * base[:, 1]) / (ref[:, 0] + 1j * ref[:, 1])))
    assert final == pytest.approx(err[-1], abs=1e-12)
    assert worst == pytest.approx(err[-len(err) // 4 :].max(), abs=1e-12)
    assert final < MAX_ORIENTATION and worst < MAX_ORIENTATION
    # Equal (u_rlv, ω_rlv) and equal start headings make the two leaders' circles translated
    # copies: their baseline is fixed in the world while each robot turns by ω_rlv t ≈ -12
    # rad. Keeping the orientation means the followers' baseline does not turn with them.
    np.testing.assert_allclose(ref, np.broadcast_to(ref[0], ref.shape), atol=1e-9)
    assert abs(traj.poses[-1, 0, 2] - traj.poses[0, 0, 2]) > 10
