"""A virtual leader's reference tick by tick: its pose and (u_rlv, ω_rlv) of eqs. (17)-(18).

The one spelling: :func:`references`, in plain floats and ``math``, which the leader process
publishes, both sims use (the fast one as arrays made by it) and the synthetic logs replay.
A reference depends only on the path (:mod:`swarm.config.paths`) and the tick, so every role
computes the same one to the bit, on any CPU.

A path of constant-(u, ω) pieces is integrated with eq. (1)'s exact arc
(:func:`swarm.law.kinematics.arc`): a tick inside one piece is ``arc(..., dt)`` — exactly the
arithmetic of a constant leader, so a config's ``u``/``omega`` (one piece) gives the
references it always gave — and a tick across a piece's end is the arcs of each part, split
at the end. The lemniscate is its closed-form pose at t = k dt. A steered leader
(:func:`steered`, realtime only) is the same arc of each tick, its (u, ω) asked anew each tick.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, NamedTuple

from swarm.config.paths import Lemniscate, Plan, Steer, default_turn_rate, figure_eight, plan_of
from swarm.law.control import Reference
from swarm.law.kinematics import arc

if TYPE_CHECKING:
    from swarm.config.model import Config, LeaderConfig

__all__ = ["Course", "courses", "references", "steered", "within_share"]


class Course(NamedTuple):
    """A leader's path, ready to drive: its start and pieces, or its lemniscate, or how it
    is steered."""

    start: tuple[float, float, float]
    plan: Plan
    lemniscate: Lemniscate | None
    steer: Steer | None = None

    @classmethod
    def of(cls, lv: LeaderConfig, cfg: Config) -> Course:
        m = cfg.robot
        start = (float(lv.start[0]), float(lv.start[1]), float(lv.start[2]))
        return cls(start, plan_of(start, lv.u, lv.omega, lv.segments, lv.waypoints,
                                  default_turn_rate(m.wheel_radius, m.max_wheel_speed,
                                                    m.axle_length)),
                   lv.lemniscate, lv.steer)


def courses(cfg: Config) -> list[Course]:
    """Every leader's course, in leader-id order."""
    return [Course.of(lv, cfg) for lv in sorted(cfg.leaders, key=lambda lv: lv.id)]


def _ends(plan: Plan) -> Iterator[tuple[float, float, float]]:
    """(end time, u, ω) of each piece in driving order, the last one holding for ever."""
    t = 0.0
    for p in plan.once:
        t += p.duration
        yield t, p.u, p.omega
    while plan.cycle:
        for p in plan.cycle:
            t += p.duration
            yield t, p.u, p.omega
    yield math.inf, *plan.hold


def references(course: Course, dt: float) -> Iterator[Reference]:
    """The reference at ticks 0, 1, 2, ...: the pose at t = k dt and the (u, ω) held from it."""
    if course.steer is not None:
        raise ValueError("a steered leader's references are made at run time (steered)")
    if course.lemniscate is not None:
        k = 0
        while True:
            yield Reference(*figure_eight(course.lemniscate, course.start, k * dt))
            k += 1
    x, y, th = course.start
    pieces = _ends(course.plan)
    end, u, w = next(pieces)
    k = 0
    while True:
        t = k * dt
        while end <= t:
            end, u, w = next(pieces)
        yield Reference(x, y, th, u, w)
        t_next = (k + 1) * dt
        if t_next <= end:
            x, y, th = arc(x, y, th, u, w, dt)
        else:  # the tick crosses piece ends: each part's own arc
            since = t
            while end < t_next:
                x, y, th = arc(x, y, th, u, w, end - since)
                since = end
                end, u, w = next(pieces)
            x, y, th = arc(x, y, th, u, w, t_next - since)
        k += 1



def steered(start: tuple[float, float, float], dt: float,
            velocity: Callable[[], tuple[float, float]]) -> Iterator[Reference]:
    """The references of a steered leader: at each tick the (u, ω) ``velocity()`` gives now,
    held over the tick (eq. (1)'s exact arc) from the pose it reached."""
    x, y, th = start
    while True:
        u, w = velocity()
        yield Reference(x, y, th, u, w)
        x, y, th = arc(x, y, th, u, w, dt)


def within_share(u: float, omega: float, r: float, L: float, cap: float
                 ) -> tuple[float, float]:
    """(u, ω) scaled down, its curvature kept, so that eq. (2)'s wheels need at most ``cap``
    rad/s: (|u| + |ω| L/2)/r <= cap. Non-finite input is none: (0, 0)."""
    if not (math.isfinite(u) and math.isfinite(omega)):
        return 0.0, 0.0
    need = (abs(u) + abs(omega) * L / 2) / r
    if need <= cap:
        return u, omega
    k = cap / need
    return u * k, omega * k
