"""The world's step: saturate the wheels, eq. (2), then eq. (1) exactly over dt."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm.law.control import wheel_command
from swarm.law.kinematics import integrate
from swarm.law.params import Body, LawParams
from swarm.law.physics import step_robots


@pytest.fixture(scope="module")
def cfg(make_config):
    return make_config([(0.0, 0.0, 0.0)])  # §6.1 robot model: r = 3.5, L = 16, 20 rad/s


def _poses(rng: np.random.Generator, n: int) -> np.ndarray:
    return np.column_stack([rng.uniform(-300, 300, (n, 2)), rng.uniform(-math.pi, math.pi, n)])


def test_commands_within_the_limit_are_applied_exactly(cfg) -> None:
    rng = np.random.default_rng(1)
    n = 200
    vmax = cfg.robot.max_speed
    u = rng.uniform(-0.5, 0.5, n) * vmax
    w = rng.uniform(-0.5, 0.5, n) * vmax / (cfg.robot.axle_length / 2)
    wl, wr = np.array([wheel_command(a, b, Body.of(cfg)) for a, b in zip(u, w, strict=True)]).T
    assert (np.abs(wl) <= cfg.robot.max_wheel_speed).all()
    assert (np.abs(wr) <= cfg.robot.max_wheel_speed).all()
    q = _poses(rng, n)
    out, ua, wa = step_robots(q, wl, wr, LawParams.of(cfg))
    np.testing.assert_allclose(ua, u, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(wa, w, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(out, integrate(q, ua, wa, cfg.run.dt))


def test_saturated_commands_stay_within_the_robot_and_keep_direction(cfg) -> None:
    rng = np.random.default_rng(2)
    n = 500
    vmax = cfg.robot.max_speed
    u = rng.uniform(-5, 5, n) * vmax
    w = rng.uniform(-5, 5, n)
    wl, wr = np.array([wheel_command(a, b, Body.of(cfg)) for a, b in zip(u, w, strict=True)]).T
    q = _poses(rng, n)
    out, ua, _ = step_robots(q, wl, wr, LawParams.of(cfg))
    assert (np.abs(ua) <= vmax * (1 + 1e-12)).all()
    assert (np.sign(ua) * np.sign(u) >= 0).all()
    # The robot moves (weakly) forward along its heading when u > 0, backward when u < 0.
    R = np.column_stack([-np.sin(q[:, 2]), np.cos(q[:, 2])])
    along = ((out[:, :2] - q[:, :2]) * R).sum(axis=1)
    assert (np.sign(along) * np.sign(u) >= 0).all()
    step = np.hypot(*(out[:, :2] - q[:, :2]).T)
    assert (step <= vmax * cfg.run.dt * (1 + 1e-12)).all()


def test_each_robot_only_moves_itself(cfg) -> None:
    rng = np.random.default_rng(3)
    q = _poses(rng, 10)
    wl, wr = rng.uniform(-30, 30, (2, 10))
    out, _, _ = step_robots(q, wl, wr, LawParams.of(cfg))
    for i in range(10):
        one, _, _ = step_robots(q[i : i + 1], wl[i : i + 1], wr[i : i + 1], LawParams.of(cfg))
        np.testing.assert_array_equal(one[0], out[i])
