"""Robot i's control law: formation eqs. (5)-(7) and tracking eqs. (16)-(18), as geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm.law.control import Reference, robot_command, wrap
from swarm.law.gradient import gradient
from swarm.law.params import Field, LawParams


def _R(theta: float) -> np.ndarray:
    """Heading of eq. (1): θ = 0 along +y."""
    return np.array([-math.sin(theta), math.cos(theta)])


@pytest.fixture(scope="module")
def cfg(make_config):
    """The §6.1 gains and potential; the robots are placed per test."""
    return make_config([(0.0, 0.0, 0.0)])


def _scene(rng: np.random.Generator, cfg) -> tuple[np.ndarray, list[tuple[float, float]]]:
    p = cfg.potential
    d = rng.uniform(p.c + 10, p.R_s * 0.9, 4)
    phi = rng.uniform(-math.pi, math.pi, 4)
    peers = np.column_stack([d * np.cos(phi), d * np.sin(phi)])
    me = np.array([*rng.uniform(-20, 20, 2), rng.uniform(-math.pi, math.pi)])
    return me, peers.tolist()


@pytest.mark.parametrize("seed", range(20))
def test_theta_d_points_down_the_gradient(cfg, seed: int) -> None:
    """The consistent eq. (7): R(θ_id) is the unit vector along -∇V_i."""
    rng = np.random.default_rng(seed)
    me, peers = _scene(rng, cfg)
    cmd = robot_command(tuple(me), peers, None, LawParams.of(cfg))
    g = gradient(me[0], me[1], peers, Field.of(cfg.potential))
    down = -np.array([g.gx, g.gy]) / math.hypot(g.gx, g.gy)
    np.testing.assert_allclose(_R(cmd.theta_d), down, atol=1e-12)

    # Headed along θ_id the robot descends at full speed k_g |∇V_i| and stops turning.
    aligned = robot_command((me[0], me[1], cmd.theta_d), peers, None, LawParams.of(cfg))
    assert aligned.u == pytest.approx(cfg.formation.k_g * math.hypot(g.gx, g.gy), rel=1e-12)
    assert aligned.omega == pytest.approx(0.0, abs=1e-12)
    # Eq. (5): u_f = -k_g ∇V_i·R_i for any heading; eq. (6): ω_f = -k_a wrap(θ_i - θ_id).
    assert cmd.u == pytest.approx(-cfg.formation.k_g * (np.array([g.gx, g.gy]) @ _R(me[2])),
                                  rel=1e-12, abs=1e-12)
    assert cmd.omega == pytest.approx(-cfg.formation.k_a * wrap(me[2] - cmd.theta_d), rel=1e-12)
    assert abs(wrap(me[2] - cmd.theta_d)) <= math.pi


@pytest.mark.parametrize("seed", range(20))
def test_printed_eq_7_heading_makes_u_f_vanish(cfg, seed: int) -> None:
    """Eq. (7) as printed, atan2(-∂V/∂y, -∂V/∂x), is ⟂ to -∇V under eq. (1): a robot that
    reached that heading would get u_f = 0 from eq. (5) and never descend."""
    rng = np.random.default_rng(seed)
    me, peers = _scene(rng, cfg)
    g = gradient(me[0], me[1], peers, Field.of(cfg.potential))
    printed = math.atan2(-g.gy, -g.gx)
    cmd = robot_command((me[0], me[1], printed), peers, None, LawParams.of(cfg))
    full = cfg.formation.k_g * math.hypot(g.gx, g.gy)
    assert abs(cmd.u) < 1e-12 * full
    assert abs(wrap(printed - cmd.theta_d)) == pytest.approx(math.pi / 2, abs=1e-12)


def test_no_neighbour_no_command(cfg) -> None:
    """∇V_i = 0 without neighbours: θ_id is undefined and kept at θ_i, so nothing moves."""
    far = [(cfg.potential.R_s, 0.0), (0.0, -1.5 * cfg.potential.R_s)]
    for peers in ([], far):
        cmd = robot_command((0.0, 0.0, 0.7), peers, None, LawParams.of(cfg))
        assert (cmd.u, cmd.omega, cmd.theta_d) == (0.0, 0.0, 0.7)
        assert not any(cmd.neighbours) and not cmd.collision


@pytest.mark.parametrize("frac", [1.0, 0.999, 0.5, 1e-9, 0.0])
def test_collision_gives_finite_command_and_flag(cfg, frac: float) -> None:
    c = cfg.potential.c
    peers = [(frac * c, 0.0), (0.0, 100.0)]
    cmd = robot_command((0.0, 0.0, 0.3), peers, None, LawParams.of(cfg))
    assert all(math.isfinite(v) for v in (cmd.u, cmd.omega, cmd.theta_d))
    assert cmd.collision
    if frac > 0:  # the field still pushes robot i (at the origin) away from the peer at +x
        assert _R(cmd.theta_d)[0] < 0


def test_on_the_leader_the_follower_copies_it(cfg) -> None:
    """E_p = 0 and θ_i = θ_rlv in eqs. (17)-(18): u_t = u_rlv, ω_t = ω_rlv exactly."""
    ref = Reference(10.0, -5.0, 0.4, 15.0, -0.1)
    cmd = robot_command((10.0, -5.0, 0.4), [], ref, LawParams.of(cfg))
    assert (cmd.u, cmd.omega) == (15.0, -0.1)


def test_tracking_corrects_along_and_across_track(cfg) -> None:
    """Leader at the origin heading +y. Behind it: speed up (eq. (17)). To its right
    (R_n = [cos θ, sin θ] of eq. (18) is the right): turn left, i.e. ω > ω_rlv."""
    tr = cfg.tracking
    ref = Reference(0.0, 0.0, 0.0, 15.0, -0.1)
    behind = robot_command((0.0, -10.0, 0.0), [], ref, LawParams.of(cfg))
    assert behind.u == pytest.approx(15.0 + tr.k1 * 10.0)
    assert behind.omega == pytest.approx(-0.1)
    right = robot_command((10.0, 0.0, 0.0), [], ref, LawParams.of(cfg))
    assert right.u == pytest.approx(15.0)
    assert right.omega == pytest.approx(-0.1 + tr.k2 * 15.0 * 10.0)
    turned = robot_command((0.0, 0.0, -0.5), [], ref, LawParams.of(cfg))
    assert turned.omega == pytest.approx(-0.1 + tr.k3 * math.sin(0.5))
    assert turned.u == pytest.approx(15.0 * math.cos(0.5))


def test_follower_started_on_its_leader_stays_on_it(make_config) -> None:
    """The closed loop of eqs. (1), (17)-(18): zero tracking error is invariant."""
    from swarm.sim.run import simulate

    start = (30.0, -40.0, 1.0)
    cfg = make_config([start], leaders=[{"id": 1, "start": list(start), "u": 15.0,
                                         "omega": -0.1, "follower": 1}],
                      run={"duration": 30.0, "dt": 0.01})
    traj = simulate(cfg)
    np.testing.assert_allclose(traj.poses[:, 0], traj.leaders[:, 0], rtol=0, atol=1e-9)
    # ... along half its circle of radius u/|ω| = 150: turned by ω T, chord 2·150·sin(1.5).
    assert traj.poses[-1, 0, 2] - start[2] == pytest.approx(-3.0, abs=1e-9)
    assert math.dist(traj.poses[-1, 0, :2], start[:2]) == pytest.approx(300 * math.sin(1.5))
