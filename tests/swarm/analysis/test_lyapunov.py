"""Lemma 1 along real closed-loop runs: V of eq. (3) and W_1 of eq. (8).

Formation only (eqs. (5)-(7), no leaders), seeded random starts, a wheel limit too generous
to act and a small dt, so the runs approximate the continuous-time system of the proof.

Continuous time: V = 2 Σ_{i<j} V_ij, so dV/dt = 2 Σ_i ∇V_i·ṙ_i = -2 k_g Σ_i e1_i², with
e1_i = ∇V_i·R_i (eq. (10)), never positive.

Discrete time, tolerance: over one zero-order-hold step u_i is frozen while R_i turns, so
ΔV = -2 k_g dt Σ e1_i² + O(dt²)|e1|. The second-order term can beat the first only where
every e1_i = O(dt), and there it is at most k_g dt³ max ė1²/8 (maximise -2a x² + b x): a third
order effect of the size of ė1² ~ (|∇V| ω)², which is tiny exactly where it can matter, at
the minimum. What remains is round-off of V itself, a sum of a few logarithms, a few ulp of V
each: the tolerance is 64 ulp of V (~1e-13 here), and the runs are checked to really descend.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from swarm.analysis.potential import J_prime, lyapunov_W1, total_potential
from swarm.config.model import Config, PotentialConfig
from swarm.sim.run import simulate
from swarm.sim.trajectory import Trajectory

DT = 0.002
GENEROUS_WHEEL_LIMIT = 1e5  # rad/s: 3.5 km/s, never reached


def _round_off(v: float) -> float:
    return 64 * math.ulp(abs(v))


def _random_starts(rng: np.random.Generator, n: int, side: float, min_gap: float) -> np.ndarray:
    pts: list[np.ndarray] = []
    while len(pts) < n:
        p = rng.uniform(0.0, side, 2)
        if all(np.hypot(*(p - q)) >= min_gap for q in pts):
            pts.append(p)
    return np.column_stack([pts, rng.uniform(-math.pi, math.pi, n)])


def _chain_starts(rng: np.random.Generator, n: int, R_s: float) -> np.ndarray:
    """Robots in a line, neighbours about R_s/2 apart: the two ends start out of range."""
    x = np.cumsum(np.r_[0.0, rng.uniform(0.51, 0.53, n - 1) * R_s])
    y = rng.uniform(-0.02, 0.02, n) * R_s
    return np.column_stack([x, y, rng.uniform(-math.pi, math.pi, n)])


@dataclass(frozen=True)
class Run:
    traj: Trajectory
    cfg: Config
    G: np.ndarray
    """∇V_i at every sample, (K+1, N, 2)."""
    V: np.ndarray
    """V of eq. (3) at every sample."""

    @property
    def e1(self) -> np.ndarray:
        """∇V_i·R_i, (K+1, N)."""
        th = self.traj.poses[..., 2]
        return -self.G[..., 0] * np.sin(th) + self.G[..., 1] * np.cos(th)

    @property
    def theta_d(self) -> np.ndarray:
        """θ_id of eq. (7) in its consistent form: R(θ_id) along -∇V_i."""
        return np.arctan2(self.G[..., 0], -self.G[..., 1])


def _fields(xy: np.ndarray, p: PotentialConfig) -> np.ndarray:
    """∇_{r_i} V_i = Σ_j J'(d_ij) (r_i - r_j)/d_ij for every sample and robot."""
    diff = xy[:, :, None, :] - xy[:, None, :, :]
    d = np.hypot(diff[..., 0], diff[..., 1])
    n = xy.shape[1]
    d[:, np.arange(n), np.arange(n)] = np.inf
    w = J_prime(d, p) / d
    return (w[..., None] * diff).sum(axis=2)


def _run(make_config, starts: np.ndarray, duration: float) -> Run:
    cfg = make_config(starts, run={"duration": duration, "dt": DT},
                      robot={"max_wheel_speed": GENEROUS_WHEEL_LIMIT})
    traj = simulate(cfg)
    xy = traj.poses[..., :2]
    return Run(traj, cfg, _fields(xy, cfg.potential),
               np.array([total_potential(q, cfg.potential) for q in xy]))


@pytest.fixture(scope="module")
def gather_runs(make_config) -> list[Run]:
    """Three robots from seeded random starts, all within R_s, until nearly at rest."""
    return [_run(make_config, _random_starts(np.random.default_rng(seed), 3, 200.0, 60.0), 20.0)
            for seed in (0, 2)]


@pytest.fixture(scope="module")
def switching_run(make_config) -> Run:
    """Three robots in a chain whose far pairs enter R_s as they gather: N_i switches."""
    return _run(make_config, _chain_starts(np.random.default_rng(5), 3, 500.0), 4.0)


def _all_runs(gather_runs: list[Run], switching_run: Run) -> list[Run]:
    return [*gather_runs, switching_run]


def test_the_wheel_limit_never_acts(gather_runs: list[Run], switching_run: Run) -> None:
    for run in _all_runs(gather_runs, switching_run):
        u = -run.cfg.formation.k_g * run.e1[:-1]
        np.testing.assert_allclose(run.traj.u, u, rtol=1e-9, atol=1e-12)


def test_switching_run_switches(switching_run: Run) -> None:
    p = switching_run.traj.poses
    d = np.hypot(*(p[:, 0, :2] - p[:, -1, :2]).T)
    R_s = switching_run.cfg.potential.R_s
    assert d[0] > R_s and d[-1] < R_s


def test_V_never_increases(gather_runs: list[Run], switching_run: Run) -> None:
    for run in _all_runs(gather_runs, switching_run):
        dV = np.diff(run.V)
        tol = _round_off(run.V.max())
        k = int(np.argmax(dV))
        assert dV[k] <= tol, f"V rose by {dV[k]:.3g} at t = {run.traj.t[k]:g} (tol {tol:.2g})"
        # Not vacuous: the formation really descends, by far more than the tolerance.
        assert run.V[0] - run.V[-1] > 1e9 * tol


def test_V_decreases_at_the_rate_of_lemma_1(gather_runs: list[Run], switching_run: Run) -> None:
    """ΔV = -2 k_g dt Σ e1_i² to first order in dt (the factor 2: V counts each pair twice)."""
    for run in _all_runs(gather_runs, switching_run):
        pred = -2 * run.cfg.formation.k_g * DT * (run.e1[:-1] ** 2).sum(axis=1)
        dV = np.diff(run.V)
        big = -pred > 1e-3 * (-pred).max()
        assert big.sum() > 500
        np.testing.assert_allclose(dV[big], pred[big], rtol=0.02)


# ---- W_1 of eq. (8), with α > 0 -------------------------------------------------------------


def _L_a(poses: np.ndarray, G: np.ndarray, p: PotentialConfig) -> np.ndarray:
    """L_a of eq. (15) for the consistent θ_id, at every sample: (K+1, N, N).

    (L_a)_ij = ∂θ_id/∂r_j · R_j, so dθ_id/dt = Σ_j (L_a)_ij u_j (eq. (12)) and, with
    u_j = -k_g e1_j, dW_1/dt = -ēᵀ C_1 ē, C_1 = [[α k_a I, -α k_g L_a/2], [-α k_g L_aᵀ/2,
    k_g I]]. Built from the Hessian of eq. (29): ∂²V_ij/∂r_i² = J'' n nᵀ + (J'/d)(I - n nᵀ)
    with J'' = -1/s² + 2 a2/s³.
    """
    n = poses.shape[1]
    diff = poses[:, :, None, :2] - poses[:, None, :, :2]
    d = np.hypot(diff[..., 0], diff[..., 1])
    d[:, np.arange(n), np.arange(n)] = np.inf
    den = p.r_d - 2 * p.c + p.R_s
    a2 = (p.R_s - p.c) * (p.r_d - p.c) / den
    s = d - p.c
    jpp = np.where(d < p.R_s, -1 / s**2 + 2 * a2 / s**3, 0.0)
    jp_d = J_prime(d, p) / d
    nn = diff[..., :, None] * diff[..., None, :] / (d**2)[..., None, None]
    H = jpp[..., None, None] * nn + jp_d[..., None, None] * (np.eye(2) - nn)  # (K, i, j, 2, 2)
    dg = -H  # ∂(∇V_i)/∂r_j for j ≠ i ...
    dg[:, np.arange(n), np.arange(n)] = H.sum(axis=2)  # ... and for j = i
    # θ_id = atan2(gx, -gy): dθ_id = (-gy dgx + gx dgy)/|g|²
    row = np.stack([-G[..., 1], G[..., 0]], axis=-1) / (G**2).sum(axis=-1)[..., None]
    R = np.stack([-np.sin(poses[..., 2]), np.cos(poses[..., 2])], axis=-1)
    return np.einsum("kia,kijab,kjb->kij", row, dg, R)


def _alpha_max(run: Run) -> np.ndarray:
    """Largest α for which C_1 ≻ 0 at each sample (Schur): α < 4 k_a / (k_g ‖L_a‖²)."""
    f = run.cfg.formation
    L = _L_a(run.traj.poses, run.G, run.cfg.potential)
    return 4 * f.k_a / (f.k_g * np.linalg.norm(L, 2, axis=(1, 2)) ** 2)


@pytest.fixture(scope="module")
def alpha_max(gather_runs: list[Run]) -> list[np.ndarray]:
    return [_alpha_max(run) for run in gather_runs]


def _W1(run: Run, alpha: float) -> np.ndarray:
    """W_1 of eq. (8) at every sample, checked against swarm.analysis.potential.lyapunov_W1."""
    e = np.angle(np.exp(1j * (run.traj.poses[..., 2] - run.theta_d)))
    W = 0.5 * (run.V + alpha * (e**2).sum(axis=1))
    for k in range(0, len(W), 487):
        q = run.traj.poses[k]
        assert lyapunov_W1(q[:, :2], q[:, 2], run.theta_d[k], alpha, run.cfg.potential) \
            == pytest.approx(W[k], rel=1e-14)
    return W


def test_L_a_predicts_the_turning_of_theta_d(gather_runs: list[Run]) -> None:
    """Eq. (12) with the consistent θ_id, against finite differences along the run."""
    for run in gather_runs:
        td, u = run.theta_d, run.traj.u
        L = _L_a(run.traj.poses, run.G, run.cfg.potential)
        for k in range(0, len(u), 997):
            pred = L[k] @ u[k]
            fd = np.angle(np.exp(1j * (td[k + 1] - td[k]))) / DT
            np.testing.assert_allclose(fd, pred, rtol=0.05, atol=0.02 * np.abs(pred).max())


@pytest.mark.parametrize("alpha", [1e-6, 1e-4])
def test_W1_decreases_wherever_C1_is_positive_definite(
    gather_runs: list[Run], alpha_max: list[np.ndarray], alpha: float
) -> None:
    for run, amax in zip(gather_runs, alpha_max, strict=True):
        W = _W1(run, alpha)
        dW = np.diff(W)
        pd = alpha < amax[:-1]
        assert pd.sum() > 1000  # the whole approach, until ∇V_i gets small
        tol = _round_off(W.max())
        assert dW[pd].max() <= tol
        assert W[0] - W[-1] > 1e9 * tol


def test_no_fixed_alpha_makes_W1_a_lyapunov_function_to_the_end(
    gather_runs: list[Run], alpha_max: list[np.ndarray]
) -> None:
    """The gap in the proof of Lemma 1: C_1 ≻ 0 needs ‖L_a‖ bounded, but (L_a)_ij carries
    1/|∇V_i| (eq. (13)), which grows without bound as the formation reaches the minimum,
    where θ_id itself (eq. (7)) is undefined. So the admissible α tends to 0 along every run
    and W_1 with any fixed α > 0 eventually rises, while V (α = 0) keeps falling.
    """
    for run, amax in zip(gather_runs, alpha_max, strict=True):
        grad = np.hypot(run.G[..., 0], run.G[..., 1]).min(axis=1)
        assert grad[-1] < 1e-2 * grad[0]
        assert amax[-1] < 1e-6 and amax[-1] < 1e-3 * amax[0]
        dW = np.diff(_W1(run, 1e-4))
        rises = dW > _round_off(run.V.max())
        assert rises.any()
        assert (amax[:-1][rises] <= 1e-4).all()  # only where C_1 is indefinite
