"""The saturated potential of eqs. (28)-(29) and the field of §3, checked as mathematics.

Reference values come from the paper's formulas written out here, and the gradient from
finite differences of V itself, never from the code's own derivative.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm.analysis.potential import J, J_prime, V, potential_of_distances, total_potential
from swarm.config.model import PotentialConfig, load_config
from swarm.law.gradient import gradient
from swarm.law.params import Field


@pytest.fixture(
    scope="module",
    params=["paper", "metres"],
)
def pot(request: pytest.FixtureRequest, configs_dir) -> PotentialConfig:
    if request.param == "paper":  # Tables 1 and 3, in cm, read from the real config
        return load_config(configs_dir / "one_leader.toml").potential
    return PotentialConfig(r_d=1.2, R_s=4.0, c=0.3)  # another scale, to catch a hard-coded one


def _a1_a2(p: PotentialConfig) -> tuple[float, float]:
    """The coefficients of eq. (29), as printed."""
    den = p.r_d - 2 * p.c + p.R_s
    return 1 / den, (p.R_s - p.c) * (p.r_d - p.c) / den


def _J_paper(d: float, p: PotentialConfig) -> float:
    """Eq. (29) as printed: ln(d - c) + a2/(d - c) - a1 (d - c)."""
    a1, a2 = _a1_a2(p)
    s = d - p.c
    return math.log(s) + a2 / s - a1 * s


def _V_i(r: np.ndarray, peers: np.ndarray, p: PotentialConfig) -> float:
    """V_i of eq. (4): V of eq. (28) summed over the given peers."""
    return float(V(np.hypot(*(r - peers).T), p).sum())


def _random_peers(rng: np.random.Generator, p: PotentialConfig, k: int) -> np.ndarray:
    """k peers around the origin, from just outside the barrier to beyond R_s."""
    d = rng.uniform(p.c + 0.05 * (p.r_d - p.c), 1.3 * p.R_s, size=k)
    phi = rng.uniform(-math.pi, math.pi, size=k)
    return np.column_stack([d * np.cos(phi), d * np.sin(phi)])


def test_J_is_eq_29(pot: PotentialConfig) -> None:
    d = np.linspace(pot.c + 1e-3 * pot.r_d, 2 * pot.R_s, 301)
    expected = [_J_paper(x, pot) for x in d]
    np.testing.assert_allclose(J(d, pot), expected, rtol=1e-13, atol=1e-13)
    inside = d < pot.R_s
    np.testing.assert_allclose(V(d, pot)[inside], np.array(expected)[inside], rtol=1e-13)
    # Eq. (28): the constant J(R_s) from R_s on.
    np.testing.assert_allclose(V(d, pot)[~inside], _J_paper(pot.R_s, pot), rtol=1e-13)


@pytest.mark.parametrize("seed", range(5))
def test_gradient_matches_finite_differences_of_V(pot: PotentialConfig, seed: int) -> None:
    rng = np.random.default_rng(seed)
    peers = _random_peers(rng, pot, 7)
    r = rng.uniform(-0.01, 0.01, size=2) * pot.r_d
    g = gradient(r[0], r[1], peers.tolist(), Field.of(pot))

    # Central differences: truncation ~h^2 V''', round-off ~eps V_i / h; h = 1e-5 r_d keeps
    # both below 1e-7 of the gradient's scale 1/r_d.
    h = 1e-5 * pot.r_d
    fd = [
        (_V_i(r + h * e, peers, pot) - _V_i(r - h * e, peers, pot)) / (2 * h)
        for e in np.eye(2)
    ]
    scale = 1 / (pot.r_d - pot.c)
    np.testing.assert_allclose([g.gx, g.gy], fd, rtol=1e-6, atol=1e-7 * scale)
    # N_i of §3: exactly the peers closer than R_s, and none of them at the barrier.
    np.testing.assert_array_equal(g.neighbours, np.hypot(*(r - peers).T) < pot.R_s)
    assert any(g.neighbours) and not all(g.neighbours)
    assert not g.collision


def test_gradient_does_not_depend_on_peer_order(pot: PotentialConfig) -> None:
    """An agent and the simulator may list peers differently; the field must be identical."""
    rng = np.random.default_rng(11)
    peers = _random_peers(rng, pot, 20)
    g = gradient(0.0, 0.0, peers.tolist(), Field.of(pot))
    for _ in range(5):
        perm = rng.permutation(len(peers))
        gp = gradient(0.0, 0.0, peers[perm].tolist(), Field.of(pot))
        assert (gp.gx, gp.gy) == (g.gx, g.gy)


def test_field_is_attraction_beyond_r_d_and_repulsion_inside(pot: PotentialConfig) -> None:
    """§3: f_ij = -∇V_ij points to the peer for d > r_d, away from it for d < r_d."""
    for d in np.linspace(pot.c * 1.01, pot.R_s * 0.99, 97):
        g = gradient(0.0, 0.0, [(d, 0.0)], Field.of(pot))
        f = -g.gx  # the peer is along +x
        if d < pot.r_d * (1 - 1e-9):
            assert f < 0, d
        elif d > pot.r_d * (1 + 1e-9):
            assert f > 0, d
        assert g.gy == 0.0


def test_J_prime_is_the_derivative_of_V(pot: PotentialConfig) -> None:
    d = np.linspace(pot.c + 0.02 * (pot.r_d - pot.c), 1.5 * pot.R_s, 401)
    d = d[np.abs(d - pot.R_s) > 1e-3 * pot.R_s]  # V is only C^1 at R_s
    h = 1e-6 * pot.r_d
    fd = (V(d + h, pot) - V(d - h, pot)) / (2 * h)
    np.testing.assert_allclose(J_prime(d, pot), fd, rtol=1e-5, atol=1e-8 / pot.r_d)


def test_J_prime_vanishes_at_r_d_and_at_R_s(pot: PotentialConfig) -> None:
    scale = 1 / (pot.r_d - pot.c)  # size of each term of J'
    assert abs(float(J_prime(pot.r_d, pot))) < 1e-13 * scale
    # The formula itself is zero at R_s (from below), so V of eq. (28) is C^1 there: a peer
    # entering range adds no force at the moment of switching.
    below = np.nextafter(pot.R_s, 0.0)
    assert abs(float(J_prime(below, pot))) < 1e-13 * scale
    left = (V(pot.R_s, pot) - V(pot.R_s * (1 - 1e-7), pot)) / (pot.R_s * 1e-7)
    assert abs(float(left)) < 1e-6 * scale
    np.testing.assert_array_equal(J_prime([pot.R_s, 1.5 * pot.R_s, 1e6 * pot.R_s], pot), 0.0)


def test_minimum_of_V_is_at_r_d(pot: PotentialConfig) -> None:
    d = np.linspace(pot.c, 2 * pot.R_s, 200_001)[1:]
    v = V(d, pot)
    step = d[1] - d[0]
    assert abs(d[np.argmin(v)] - pot.r_d) <= step
    v_min = float(V(pot.r_d, pot))
    assert (v >= v_min - 1e-12).all()
    # Strictly decreasing up to r_d, strictly increasing from r_d to R_s, then flat.
    assert (np.diff(v[d < pot.r_d]) < 0).all()
    rising = (d > pot.r_d) & (d < pot.R_s)
    assert (np.diff(v[rising]) > 0).all()
    assert (v[d >= pot.R_s] == v[d >= pot.R_s][0]).all()
    assert v_min < float(V(pot.R_s, pot))


def test_V_goes_to_infinity_at_the_barrier(pot: PotentialConfig) -> None:
    """Definition 1.1: V -> inf as d -> c, like a2 / (d - c) (eq. (29))."""
    _, a2 = _a1_a2(pot)
    d = pot.c + (pot.r_d - pot.c) * np.logspace(-1, -12, 12)
    v = V(d, pot)
    assert (np.diff(v) > 0).all()
    s = d - pot.c  # exact (Sterbenz): the distance to the barrier V actually saw
    # J(c + s) s = a2 + s ln s - a1 s^2 -> a2.
    np.testing.assert_allclose(v[-3:] * s[-3:], a2, rtol=1e-8)
    assert np.isposinf(V([pot.c, pot.c / 2, 0.0], pot)).all()


def test_no_nan_at_or_inside_the_barrier(pot: PotentialConfig) -> None:
    d = np.array([np.nextafter(pot.c, np.inf), pot.c, np.nextafter(pot.c, 0), pot.c / 2,
                  1e-6 * pot.c, 0.0])
    jp = J_prime(d, pot)
    assert np.isfinite(jp).all()
    assert (jp < 0).all()  # still a repulsion
    for dist in d:
        g = gradient(0.0, 0.0, [(dist, 0.0), (0.0, pot.r_d * 1.5)], Field.of(pot))
        assert math.isfinite(g.gx) and math.isfinite(g.gy), dist
        assert g.collision == (dist <= pot.c), dist
        assert all(g.neighbours)
        if dist > 0:  # pushes robot i (at the origin) away from the peer along +x
            assert -g.gx < 0, dist


def test_total_potential_is_eq_3(pot: PotentialConfig) -> None:
    """V = Σ_i V_i (eq. (3)) with every V_ij saturated as eq. (28): each pair counted twice."""
    rng = np.random.default_rng(3)
    xy = rng.uniform(0, 1.2 * pot.R_s, size=(8, 2))
    d = np.hypot(*(xy[:, None, :] - xy[None, :, :]).T)
    assert (d[np.triu_indices(8, 1)] >= pot.R_s).any()  # some pairs out of range
    expected = sum(_J_paper(min(d[i, j], pot.R_s), pot)
                   for i in range(8) for j in range(8) if i != j)
    assert total_potential(xy, pot) == pytest.approx(expected, rel=1e-12)


def test_total_potential_is_continuous_where_the_topology_switches(pot: PotentialConfig) -> None:
    """A pair crossing R_s changes N_i but not V: V_ij(R_s) = J(R_s) on both sides (eq. (28)).

    Otherwise V would jump by 2 J(R_s) whenever robots gather, and no longer be a Lyapunov
    function of the switching topology.
    """
    eps = 1e-9 * pot.R_s
    inside = total_potential(np.array([[0.0, 0.0], [pot.R_s - eps, 0.0]]), pot)
    outside = total_potential(np.array([[0.0, 0.0], [pot.R_s + eps, 0.0]]), pot)
    assert inside == pytest.approx(outside, rel=1e-9, abs=1e-9)
    assert outside == pytest.approx(2 * _J_paper(pot.R_s, pot), rel=1e-12)


def test_potential_of_distances_is_total_potential(pot: PotentialConfig) -> None:
    """The float form (the recorder's potential channel) against the array form and the
    printed eq. (29): pairs between c and R_s and beyond R_s; +inf at the barrier."""
    rng = np.random.default_rng(3)
    checked = 0
    for n in (2, 3, 12, 12, 12):
        xy = rng.uniform(-pot.R_s, pot.R_s, (n, 2))
        i, j = np.triu_indices(n, k=1)
        ds = np.hypot(*(xy[i] - xy[j]).T)
        if ds.min() <= pot.c:
            continue
        got = potential_of_distances(ds.tolist(), pot)
        assert isinstance(got, float)
        assert got == pytest.approx(total_potential(xy, pot), rel=1e-13)
        printed = 2 * sum(_J_paper(min(d, pot.R_s), pot) for d in ds.tolist())
        assert got == pytest.approx(printed, rel=1e-13)
        checked += 1
    assert checked >= 3
    assert potential_of_distances([pot.r_d, pot.c], pot) == math.inf
    assert potential_of_distances([], pot) == 0.0
