"""The law's parameters, built once from the config: :class:`LawParams`.

The law's functions take these records, never the config: the agent, the world's simulated
robots, both simulators and the compiled loop build one :class:`LawParams` with
:meth:`LawParams.of` where they start, and hand it (or the one record a function needs)
down. Each record is a named tuple of floats and flags: immutable, and what numba's compiled
loop (:mod:`swarm.sim.kernel`) takes as it is. No numpy here, so an agent process, whose law
this is, does not load it. Lengths in the config's unit, angles in rad, times in s, wheel
speeds in rad/s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple

from swarm.config.safety import reach, top_speed

if TYPE_CHECKING:
    from swarm.config.model import Config, PotentialConfig

__all__ = ["COLLISION_MARGIN", "NO_ACTUATION", "NO_OBSTACLES", "NO_SAFETY", "Actuation", "Body",
           "Field", "Gains", "LawParams", "Obstacles", "Safety", "coefficients",
           "eq29_coefficients"]

COLLISION_MARGIN = 1e-3
"""How far above the barrier a distance d <= c is evaluated, relative to r_d - c: a huge but
finite repulsion, never NaN or infinity (the wheel-speed limit bounds what it does)."""


def coefficients(p: PotentialConfig) -> tuple[float, float]:
    """a_1 and a_2 of eq. (29)."""
    return eq29_coefficients(p.c, p.r_d, p.R_s)


def eq29_coefficients(c: float, r_d: float, R_s: float) -> tuple[float, float]:
    """a_1 and a_2 of eq. (29) for a barrier at c and J' zero at r_d and R_s."""
    den = r_d - 2 * c + R_s
    return 1.0 / den, (R_s - c) * (r_d - c) / den


class Field(NamedTuple):
    """The constants of eq. (4)'s pair term (:func:`swarm.law.gradient.pair_force`): R_s, c,
    the collision floor of s = d - c, and a_1, a_2 of eq. (29)."""

    R_s: float
    c: float
    floor: float
    a1: float
    a2: float

    @classmethod
    def of(cls, p: PotentialConfig) -> Field:
        a1, a2 = coefficients(p)
        return cls(p.R_s, p.c, COLLISION_MARGIN * (p.r_d - p.c), a1, a2)


class Gains(NamedTuple):
    """k_g, k_a of eqs. (5)-(6) and k_1, k_2, k_3 of eqs. (17)-(18)."""

    k_g: float
    k_a: float
    k1: float
    k2: float
    k3: float

    @classmethod
    def of(cls, cfg: Config) -> Gains:
        f, tr = cfg.formation, cfg.tracking
        return cls(f.k_g, f.k_a, tr.k1, tr.k2, tr.k3)


class Body(NamedTuple):
    """A robot's wheel radius r and axle length L (eq. (2)), its wheel-speed limit, and the
    tick dt (eq. (1) integrated over it)."""

    r: float
    L: float
    max_wheel_speed: float
    dt: float

    @classmethod
    def of(cls, cfg: Config) -> Body:
        m = cfg.robot
        return cls(m.wheel_radius, m.axle_length, m.max_wheel_speed, cfg.run.dt)


class Actuation(NamedTuple):
    """The wheels' ``[realism]`` terms, ready to apply (:func:`swarm.law.actuation.actuate`):
    ``keep`` = e^{-dt/τ} and ``mean`` = τ/dt (1 - keep) of the lag (``lags``), the speed
    ``quantum`` (0: none), whether the wheels ``slips``."""

    lags: bool
    keep: float
    mean: float
    quantum: float
    slips: bool

    @classmethod
    def of(cls, cfg: Config) -> Actuation:
        """The terms of a config (the exponential computed once, here, in Python)."""
        r, dt = cfg.realism, cfg.run.dt
        if r.wheel_lag > 0:
            keep = math.exp(-dt / r.wheel_lag)
            mean = r.wheel_lag / dt * -math.expm1(-dt / r.wheel_lag)
        else:
            keep, mean = 0.0, 1.0
        return cls(r.wheel_lag > 0, keep, mean, r.wheel_quantum, r.slip > 0)


NO_ACTUATION = Actuation(False, 0.0, 1.0, 0.0, False)
"""Wheels that turn at the saturated command (a config without actuation terms)."""


class Safety(NamedTuple):
    """The safety filter's constants (:mod:`swarm.law.safety`), from ``[safety]``: whether it
    is ``on``, the projection distance d, γ/2, the projected points' squared safety distance
    (radius + 2d)², the squared centres' distance a neighbour's constraint can bind within
    (:func:`swarm.config.safety.reach`), the wheel rows' κ = L/(2d) and v_max = r ω_max, an
    obstacle's margin radius + d beyond its own radius, and the top speed of the projected
    point within the wheel limits, z_max = v_max max(1, 1/κ) (an obstacle's row binds only
    within what it can cover: :func:`swarm.law.safety.obstacle_row`)."""

    on: bool
    d: float
    half_gain: float
    R2: float
    reach2: float
    kappa: float
    v_max: float
    margin: float
    z_max: float

    @classmethod
    def of(cls, cfg: Config) -> Safety:
        s = cfg.safety
        if s is None:
            return NO_SAFETY
        d = s.distance(cfg.robot.axle_length)
        kappa = cfg.robot.axle_length / (2 * d)
        far = reach(s.radius, d, s.gain, cfg.robot.max_speed, kappa)
        return cls(True, d, s.gain / 2, (s.radius + 2 * d) ** 2, far * far, kappa,
                   cfg.robot.max_speed, s.radius + d, top_speed(cfg.robot.max_speed, kappa))


NO_SAFETY = Safety(False, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
"""No filter (a config without ``[safety]``)."""


class Obstacles(NamedTuple):
    """The obstacles as segments (ax, ay)-(bx, by) with a radius (a disc: a = b), and the
    constants of their term (:mod:`swarm.law.obstacles`): tuples in Python, arrays in the
    compiled loop."""

    ax: Sequence[float]
    ay: Sequence[float]
    bx: Sequence[float]
    by: Sequence[float]
    radius: Sequence[float]
    gain: float
    clearance: float
    reach: float
    floor: float
    a1: float
    a2: float

    @classmethod
    def of(cls, cfg: Config) -> Obstacles:
        av, pot = cfg.avoidance, cfg.potential
        reach = av.reach_with(pot.r_d)
        c = av.clearance
        a1, a2 = eq29_coefficients(c, reach, pot.R_s)  # c -> clearance, r_d -> reach
        segs = [ob.segment for ob in cfg.obstacles]
        return cls(tuple(s[0] for s in segs), tuple(s[1] for s in segs),
                   tuple(s[2] for s in segs), tuple(s[3] for s in segs),
                   tuple(float(ob.radius) for ob in cfg.obstacles), av.gain, c, reach,
                   COLLISION_MARGIN * (reach - c), a1, a2)


NO_OBSTACLES = Obstacles((), (), (), (), (), 1.0, 0.0, 1.0, 1e-3, 1.0, 0.0)
"""An empty field (the law without obstacles)."""


class LawParams(NamedTuple):
    """Every parameter of the law of one run: the pair term, the gains, the body and tick,
    the wheels' actuation, the safety filter, the obstacles."""

    field: Field
    gains: Gains
    body: Body
    actuation: Actuation
    safety: Safety = NO_SAFETY
    obstacles: Obstacles = NO_OBSTACLES

    @classmethod
    def of(cls, cfg: Config) -> LawParams:
        return cls(Field.of(cfg.potential), Gains.of(cfg), Body.of(cfg), Actuation.of(cfg),
                   Safety.of(cfg), Obstacles.of(cfg))
