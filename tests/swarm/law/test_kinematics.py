"""Eq. (1) integrated over a zero-order-hold step, and the wheel transform of eq. (2)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm.law.kinematics import integrate
from swarm.law.params import Body
from swarm.law.physics import applied, applied_over
from swarm.law.wheels import unicycle_to_wheels, wheels_to_unicycle

R_WHEEL, AXLE = 3.5, 16.0  # cm, the robot of the paper configs


def test_eq_2_matrix() -> None:
    """The columns of eq. (2): one wheel at a time."""
    r, L = R_WHEEL, AXLE
    np.testing.assert_allclose(wheels_to_unicycle(1.0, 0.0, r, L), (r / 2, -r / L))
    np.testing.assert_allclose(wheels_to_unicycle(0.0, 1.0, r, L), (-r / 2, -r / L))
    # Wheels opposite at equal speed drive straight, equal wheels spin on the spot.
    np.testing.assert_allclose(wheels_to_unicycle(2.0, -2.0, r, L), (2 * r, 0.0))
    np.testing.assert_allclose(wheels_to_unicycle(2.0, 2.0, r, L), (0.0, -4 * r / L))


@pytest.mark.parametrize("seed", range(3))
def test_wheel_transform_round_trips(seed: int) -> None:
    rng = np.random.default_rng(seed)
    u = rng.normal(0, 50, 1000)
    w = rng.normal(0, 3, 1000)
    r, L = rng.uniform(0.5, 10), rng.uniform(5, 50)
    wl, wr = unicycle_to_wheels(u, w, r, L)
    u2, w2 = wheels_to_unicycle(wl, wr, r, L)
    np.testing.assert_allclose(u2, u, rtol=1e-12, atol=1e-12 * 50)
    np.testing.assert_allclose(w2, w, rtol=1e-12, atol=1e-12 * 3)
    wl2, wr2 = unicycle_to_wheels(*wheels_to_unicycle(wl, wr, r, L), r, L)
    np.testing.assert_allclose(np.column_stack([wl2, wr2]), np.column_stack([wl, wr]),
                               rtol=1e-12, atol=1e-12 * np.abs(wl).max())


@pytest.mark.parametrize("seed", range(3))
def test_saturation_never_reverses_u_or_omega(seed: int) -> None:
    rng = np.random.default_rng(seed)
    limit = 20.0
    wl, wr = rng.normal(0, 40, (2, 10_000))  # most beyond the limit
    sl, sr = np.clip(wl, -limit, limit), np.clip(wr, -limit, limit)
    assert (np.abs(sl) <= limit).all() and (np.abs(sr) <= limit).all()
    within = (np.abs(wl) <= limit) & (np.abs(wr) <= limit)
    assert within.any() and (~within).any()
    np.testing.assert_array_equal(sl[within], wl[within])
    np.testing.assert_array_equal(sr[within], wr[within])

    u, w = wheels_to_unicycle(wl, wr, R_WHEEL, AXLE)
    us, ws = applied_over(wl, wr, Body(R_WHEEL, AXLE, limit, 0.1))
    # the one spelling, element by element, is eq. (2) of the clipped wheels to the bit
    assert np.array_equal(us, wheels_to_unicycle(sl, sr, R_WHEEL, AXLE)[0])
    assert np.array_equal(ws, wheels_to_unicycle(sl, sr, R_WHEEL, AXLE)[1])
    assert applied(float(wl[0]), float(wr[0]), Body(R_WHEEL, AXLE, limit, 0.1)) == (us[0], ws[0])
    assert (np.sign(us) * np.sign(u) >= 0).all()  # kept or zeroed, never reversed
    assert (np.sign(ws) * np.sign(w) >= 0).all()
    # u is zeroed only when both wheels saturate on the same side.
    zeroed = (us == 0) & (u != 0)
    assert ((np.abs(wl[zeroed]) >= limit) & (np.sign(wl[zeroed]) == np.sign(wr[zeroed]))).all()
    assert (np.abs(us) <= R_WHEEL * limit + 1e-12).all()


def _rk4(q: np.ndarray, u: np.ndarray, w: np.ndarray, dt: float, n: int) -> np.ndarray:
    """Eq. (1) by classical RK4 with n substeps: the reference the exact arc must match."""

    def f(s: np.ndarray) -> np.ndarray:
        return np.column_stack([-u * np.sin(s[:, 2]), u * np.cos(s[:, 2]), w])

    h = dt / n
    s = q.copy()
    for _ in range(n):
        k1 = f(s)
        k2 = f(s + h / 2 * k1)
        k3 = f(s + h / 2 * k2)
        k4 = f(s + h * k3)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


@pytest.mark.parametrize("dt", [0.01, 0.5])
def test_exact_integration_matches_fine_rk4(dt: float) -> None:
    rng = np.random.default_rng(7)
    n = 64
    q = np.column_stack([rng.uniform(-500, 500, (n, 2)), rng.uniform(-10, 10, n)])
    u = rng.normal(0, 40, n)
    # ω = 0 exactly, tiny, moderate, and large: ω dt from 1 rad to about three turns.
    w = np.concatenate([np.zeros(8), rng.normal(0, 1e-9, 8), rng.normal(0, 2, 24),
                        rng.choice([-1, 1], 24) * rng.uniform(1, 20, 24) / dt])
    assert (np.abs(w) * dt > 2 * math.pi).any()
    exact = integrate(q, u, w, dt)
    ref = _rk4(q, u, w, dt, 10_000)
    # RK4 error ~ (|ω| h)^4 per unit of travel, far below 1e-9 cm here.
    np.testing.assert_allclose(exact[:, :2], ref[:, :2], rtol=0, atol=1e-9 * 40 * dt + 1e-10)
    np.testing.assert_allclose(exact[:, 2], ref[:, 2], rtol=0, atol=1e-12 * np.abs(ref[:, 2]).max())


def test_straight_line_and_spin_in_place() -> None:
    q = np.array([[1.0, 2.0, 0.0], [1.0, 2.0, math.pi / 2], [1.0, 2.0, 0.3]])
    out = integrate(q, np.array([10.0, 10.0, 0.0]), np.array([0.0, 0.0, 5.0]), 0.5)
    np.testing.assert_allclose(out[0], [1.0, 7.0, 0.0], atol=1e-12)  # θ = 0 drives along +y
    np.testing.assert_allclose(out[1], [-4.0, 2.0, math.pi / 2], atol=1e-12)  # θ = π/2: -x
    np.testing.assert_allclose(out[2], [1.0, 2.0, 2.8], atol=1e-12)


def test_exact_steps_compose() -> None:
    """For a constant (u, ω) the exact flow is a semigroup: one step of 2dt is two of dt."""
    rng = np.random.default_rng(8)
    q = np.column_stack([rng.uniform(-100, 100, (50, 2)), rng.uniform(-4, 4, 50)])
    u, w = rng.normal(0, 30, 50), rng.normal(0, 5, 50)
    two = integrate(integrate(q, u, w, 0.2), u, w, 0.3)
    one = integrate(q, u, w, 0.5)
    np.testing.assert_allclose(two, one, rtol=0, atol=1e-11)


def test_arc_stays_on_its_circle() -> None:
    """With ω ≠ 0 the robot moves on a circle about r - (u/ω) R_n, R_n = [cos θ, sin θ]."""
    rng = np.random.default_rng(9)
    q = np.column_stack([rng.uniform(-100, 100, (50, 2)), rng.uniform(-4, 4, 50)])
    u, w = rng.normal(0, 30, 50), rng.choice([-1, 1], 50) * rng.uniform(0.1, 5, 50)

    def centre(s: np.ndarray) -> np.ndarray:
        # ṙ = u R(θ), Ṙ = -ω [cos θ, sin θ]: the centre of curvature is r - (u/ω) R_n.
        return s[:, :2] - (u / w)[:, None] * np.column_stack([np.cos(s[:, 2]), np.sin(s[:, 2])])

    out = integrate(q, u, w, 0.7)
    np.testing.assert_allclose(centre(out), centre(q), rtol=0, atol=1e-9)
