"""The saturation at R_s, closed loop: out of range means no force at all (§3, eq. (28))."""

from __future__ import annotations

import numpy as np

from swarm.sim.run import simulate


def test_a_robot_alone_stands_still(make_config) -> None:
    cfg = make_config([(12.0, -7.0, 2.5)], run={"duration": 5.0, "dt": 0.01})
    traj = simulate(cfg)
    assert (traj.poses == traj.poses[0]).all()
    assert (traj.u == 0).all() and (traj.omega == 0).all()


def test_robots_out_of_range_stand_still(make_config) -> None:
    """Two robots just beyond R_s and a third far off: nobody has a neighbour."""
    R_s = 500.0
    cfg = make_config([(0.0, 0.0, 0.3), (R_s * 1.0001, 0.0, -1.0), (0.0, 3 * R_s, 3.0)],
                      run={"duration": 5.0, "dt": 0.01})
    assert cfg.potential.R_s == R_s
    traj = simulate(cfg)
    assert (traj.poses == traj.poses[0]).all()


def test_a_far_group_does_not_affect_a_formation(make_config) -> None:
    """Group A (the §6.1 robots and leader) with and without a group B beyond R_s."""
    a = [(0.0, 0.0, 0.0), (125.0, 0.0, 0.0), (0.0, -125.0, 0.0)]
    leader = {"id": 1, "start": [0.0, 0.0, 0.0], "u": 15.0, "omega": -0.1, "follower": 1}
    rng = np.random.default_rng(4)
    # B sits just beyond R_s of A's reach: A's circle (radius 150 about (-150, 0)) and its
    # formation stay within x < 200, so B at x > 760 is never within R_s = 500 of it.
    b = [(x, y, th) for x, y, th in zip(rng.uniform(760, 900, 4), rng.uniform(-200, 200, 4),
                                        rng.uniform(-3, 3, 4), strict=True)]
    run = {"duration": 20.0, "dt": 0.01}
    alone = simulate(make_config(a, leaders=[leader], run=run))
    both = simulate(make_config(a + b, leaders=[leader], run=run))

    pa, pb = both.poses[:, :3, :2], both.poses[:, 3:, :2]
    gap = np.hypot(*(pa[:, :, None, :] - pb[:, None, :, :]).transpose(3, 0, 1, 2)).min()
    assert 500.0 < gap < 1.01 * 500.0 * 1.2  # beyond R_s, but close to it
    assert np.ptp(both.poses[:, 3:, :2]) > 0  # B itself moves (it gathers)
    np.testing.assert_array_equal(both.poses[:, :3], alone.poses)
    np.testing.assert_array_equal(both.u[:, :3], alone.u)
    np.testing.assert_array_equal(both.leaders, alone.leaders)
