"""A virtual leader's path: the ``[[leaders]]`` keys beside ``start``, and what they mean.

A leader drives one of four paths, given in its table in place of ``u`` and ``omega``:

- ``u``, ``omega`` — the paper's constant (u_rlv, ω_rlv): a circle or a line (one segment);
- ``segments = [{ duration, u, omega }, ...]`` — a schedule of constant (u, ω), each held for
  its duration, the last one's held after the end;
- ``waypoints = { points, speed, dwell, turn_rate, after }`` — driven as a unicycle: turn in
  place at ``turn_rate`` towards the next point, drive straight to it at ``speed``, wait
  ``dwell`` s; after the last point ``stop`` (stand still) or ``loop`` (on to the first again);
- ``lemniscate = { a, period }`` — a figure eight (Gerono's lemniscate) through ``start``;
- ``steer = { topic, share, timeout }`` — steered live from a ROS 2 ``geometry_msgs/msg/Twist``
  topic (a joystick, ``teleop_twist_keyboard``), realtime only (:mod:`leader.steer`).

The first three are a sequence of constant-(u, ω) pieces (:func:`pieces`), which
:mod:`swarm.law.paths` integrates with eq. (1)'s exact arc; the lemniscate is a formula in
time (:func:`figure_eight`), its (u, ω) from its derivatives, so the followers' feed-forward
of eqs. (17)-(18) is the curve's own. Everything here is plain floats and ``math`` (the same
on every CPU), so every role computes the same path from the checked config.
"""

from __future__ import annotations

import math
from enum import StrEnum
from typing import Annotated, NamedTuple

from pydantic import BaseModel, ConfigDict, Field

from swarm.wire.messages import LIMIT

__all__ = ["AfterLast", "Lemniscate", "Piece", "Plan", "Segment", "Steer", "Waypoints",
           "default_turn_rate", "figure_eight", "path_problems", "plan_of", "top_speed"]

_Positive = Annotated[float, Field(gt=0, le=LIMIT, allow_inf_nan=False, strict=True)]
_Finite = Annotated[float, Field(ge=-LIMIT, le=LIMIT, allow_inf_nan=False, strict=True)]
_NonNegative = Annotated[float, Field(ge=0, le=LIMIT, allow_inf_nan=False, strict=True)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Segment(_Model):
    """One piece of a schedule: (u, ω) held for ``duration`` s."""

    duration: _Positive
    u: _Finite
    omega: _Finite


class AfterLast(StrEnum):
    STOP = "stop"
    """Stand still at the last point."""
    LOOP = "loop"
    """Drive on to the first point, and round again, for the whole run."""


class Waypoints(_Model):
    """Points the leader drives through, in order, from its start."""

    points: Annotated[list[tuple[_Finite, _Finite]], Field(min_length=1)]
    speed: _Positive
    """Cruise speed on the straight legs (length unit / s)."""
    turn_rate: _Positive | None = None
    """|ω| of the turns in place (rad/s); default half the rate the wheels allow, r w_max / L."""
    dwell: _NonNegative = 0.0
    """Seconds the leader stands at each point."""
    after: AfterLast = AfterLast.STOP


class Lemniscate(_Model):
    """Gerono's lemniscate (a figure eight) through the leader's start, in its start heading.

    In the frame of the start pose, with e_1 and e_2 the start heading R(θ_0) turned by -45°
    and +45°: p(φ) = start + a (sin φ e_1 + sin φ cos φ e_2), φ = 2π t / period. The curve
    crosses itself at the start, where its tangent is R(θ_0); its lobes reach a from it.
    """

    a: _Positive
    """Half-length of the figure (length unit)."""
    period: _Positive
    """Seconds per lap."""


class Steer(_Model):
    """A leader steered live: its (u, ω) from the latest Twist on ``topic`` (over rmw_zenoh,
    on the ``[ros2]`` router: ``linear.x`` in m/s, ``angular.z`` in rad/s, REP 103), scaled
    down to at most ``share`` of the wheels' limit, zero once no publisher of the topic is
    left (or, with ``timeout``, once no Twist came for that many wall seconds)."""

    topic: Annotated[str, Field(pattern=r"^/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")
                     ] = "/cmd_vel"
    share: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False, strict=True)] = 0.5
    """The largest share of the wheel limit the reference takes ((|u| + |ω| L/2)/r at most
    share · max_wheel_speed): the followers need the rest to correct their errors."""
    timeout: _Positive | None = None

    @property
    def ros_topic(self) -> str:
        """The topic's fully qualified name."""
        return self.topic if self.topic.startswith("/") else f"/{self.topic}"


class Piece(NamedTuple):
    """A constant (u, ω) held for ``duration`` s (``math.inf``: for ever)."""

    duration: float
    u: float
    omega: float


class Plan(NamedTuple):
    """A leader's path made of pieces: ``once`` driven first, then ``cycle`` repeated for ever
    (when not empty), else ``hold`` (u, ω) for ever."""

    once: tuple[Piece, ...]
    cycle: tuple[Piece, ...]
    hold: tuple[float, float]


def default_turn_rate(r: float, limit: float, axle: float) -> float:
    """|ω| of a waypoint turn unless given: half the rate the wheels allow, 2 r w_max / L
    (eq. (2) with the wheels at ±w_max)."""
    return r * limit / axle


def heading_to(dx: float, dy: float) -> float:
    """The θ of eq. (1) whose heading R(θ) = [-sin θ, cos θ] points along (dx, dy)."""
    return math.atan2(-dx, dy)


def _turn(a: float) -> float:
    """An angle wrapped to [-π, π] (the shorter turn)."""
    return math.remainder(a, math.tau)


def _legs(start: tuple[float, float, float], points: list[tuple[float, float]],
          w: Waypoints, turn_rate: float) -> tuple[list[Piece], float]:
    """The pieces from ``start`` through ``points``, and the heading they end in."""
    x, y, th = start
    out: list[Piece] = []
    for px, py in points:
        dx, dy = px - x, py - y
        target = heading_to(dx, dy)
        turn = _turn(target - th)
        if turn != 0.0:
            out.append(Piece(abs(turn) / turn_rate, 0.0, math.copysign(turn_rate, turn)))
        out.append(Piece(math.sqrt(dx * dx + dy * dy) / w.speed, w.speed, 0.0))
        if w.dwell > 0:
            out.append(Piece(w.dwell, 0.0, 0.0))
        x, y, th = px, py, target
    return out, th


def plan_of(start: tuple[float, float, float], u: float | None, omega: float | None,
            segments: list[Segment] | None, waypoints: Waypoints | None,
            default_turn_rate: float) -> Plan:
    """The pieces of a leader's path other than the lemniscate (given by its formula)."""
    if segments is not None:
        once = tuple(Piece(s.duration, s.u, s.omega) for s in segments)
        return Plan(once, (), (once[-1].u, once[-1].omega))
    if waypoints is not None:
        rate = waypoints.turn_rate or default_turn_rate
        first, th = _legs(start, waypoints.points, waypoints, rate)
        if waypoints.after is AfterLast.STOP:
            return Plan(tuple(first), (), (0.0, 0.0))
        end = (*waypoints.points[-1], th)  # the cycle's last leg ends in this heading too
        cycle, _ = _legs(end, waypoints.points, waypoints, rate)
        return Plan(tuple(first), tuple(cycle), (0.0, 0.0))
    return Plan((), (), (u or 0.0, omega or 0.0))


def figure_eight(lem: Lemniscate, start: tuple[float, float, float], t: float
                 ) -> tuple[float, float, float, float, float]:
    """The leader on ``lem`` at time t: (x, y, θ, u, ω), θ continuous (no jump of 2π).

    With φ = 2π t / period and d = (cos φ, cos 2φ) the direction of dp/dφ in (e_1, e_2):
    u = a φ' |d|, ω = φ' (d_1 d_2' - d_2 d_1') / |d|² (the turning of d), θ = θ_0 + α - π/4,
    α the angle of d from e_1. d never points along +e_2 (cos 2φ > 0 needs |cos φ| > 1/√2),
    so α = atan2(d_1, -d_2) - π/2 is continuous, and α = π/4 at φ = 0.
    """
    x0, y0, th0 = start
    rate = math.tau / lem.period
    phi = rate * t
    s, c = math.sin(phi), math.cos(phi)
    s2, c2 = math.sin(2 * phi), math.cos(2 * phi)
    hs, hc = math.sin(th0), math.cos(th0)
    r = math.sqrt(0.5)
    e1x, e1y = r * (-hs + hc), r * (hc + hs)  # (R + R_n)/√2, R = [-sin, cos], R_n = [cos, sin]
    e2x, e2y = r * (-hs - hc), r * (hc - hs)  # (R - R_n)/√2
    p1, p2 = lem.a * s, lem.a * s * c
    d1, d2 = c, c2
    n2 = d1 * d1 + d2 * d2
    u = lem.a * rate * math.sqrt(n2)
    omega = rate * (d1 * (-2.0 * s2) - d2 * (-s)) / n2
    alpha = math.atan2(d1, -d2) - math.pi / 2
    return (x0 + p1 * e1x + p2 * e2x, y0 + p1 * e1y + p2 * e2y, th0 + alpha - math.pi / 4,
            u, omega)


def _wheel_problem(where: str, u: float, omega: float, r: float, half_axle: float,
                   limit: float) -> str | None:
    """Why (u, ω) cannot be driven within the wheel limit (eq. (2)'s wheels at most
    (|u| + |ω| L/2)/r), or None."""
    if abs(u) / r > limit:
        return (f"{where}: a speed of {abs(u):g} needs wheels at {abs(u) / r:g} rad/s, beyond "
                f"robot.max_wheel_speed = {limit:g}")
    need = (abs(u) + abs(omega) * half_axle) / r
    if need > limit:
        return (f"{where}: a turn of {omega:g} rad/s at {u:g} is tighter than the wheels allow "
                f"(it needs {need:g} rad/s, robot.max_wheel_speed = {limit:g})")
    return None


def path_problems(where: str, start: tuple[float, float, float], u: float | None,
                  omega: float | None, segments: list[Segment] | None,
                  waypoints: Waypoints | None, lemniscate: Lemniscate | None,
                  steer: Steer | None, *, r: float, axle: float, limit: float, dt: float,
                  duration: float, realtime: bool) -> list[str]:
    """One line per reason this leader's path cannot be followed by robots whose wheels turn
    at most ``limit`` rad/s (radius ``r``, axle ``axle``), in ticks of ``dt``."""
    given = [name for name, v in (("u", u), ("omega", omega), ("segments", segments),
                                  ("waypoints", waypoints), ("lemniscate", lemniscate),
                                  ("steer", steer)) if v is not None]
    if given not in (["u", "omega"], ["segments"], ["waypoints"], ["lemniscate"], ["steer"]):
        return [f"{where}: give one path: u and omega, segments, waypoints, lemniscate or "
                f"steer (given: {', '.join(given) or 'none'})"]
    if steer is not None:
        return [] if realtime else [
            f'{where}.steer: a steered leader needs run.mode = "realtime" (its references come '
            "from a person at run time: lockstep and swarm sim cannot reproduce them)"]
    if segments == []:
        return [f"{where}.segments: needs at least one segment"]
    problems = []
    if waypoints is not None:
        step = waypoints.speed * dt
        ring = waypoints.points + ([waypoints.points[0]] if waypoints.after is AfterLast.LOOP
                                   and len(waypoints.points) > 1 else [])
        here = start[:2]
        for k, p in enumerate(ring):
            gap = math.dist(here, p)
            if gap < step:
                prev = "its start" if k == 0 else f"point {k - 1}"
                problems.append(
                    f"{where}.waypoints.points[{k % len(waypoints.points)}]: {gap:g} from "
                    f"{prev}, closer than a tick's travel ({waypoints.speed:g} * {dt:g})")
            here = p
        if waypoints.after is AfterLast.LOOP and len(waypoints.points) < 2:
            problems.append(f"{where}.waypoints.after: a loop needs two points or more")
    plan = plan_of(start, u, omega, segments, waypoints, default_turn_rate(r, limit, axle))
    pieces = [*plan.once, *plan.cycle, Piece(math.inf, *plan.hold)]
    if lemniscate is not None:  # one lap (or the run), at every tick or 100,000 times
        span = min(lemniscate.period, duration)
        n = min(max(round(span / dt), 1), 100_000)
        pieces = [Piece(dt, *figure_eight(lemniscate, start, span * k / n)[3:])
                  for k in range(n + 1)]
    for piece in pieces:
        problem = _wheel_problem(where, piece.u, piece.omega, r, axle / 2, limit)
        if problem is not None:
            return [*problems, problem]
    return problems


def top_speed(u: float | None, segments: list[Segment] | None, waypoints: Waypoints | None,
              lemniscate: Lemniscate | None, steer: Steer | None, max_speed: float) -> float:
    """The leader's largest |u| (a bound on how far it can go); ``max_speed`` the wheels'."""
    if steer is not None:
        return steer.share * max_speed
    if lemniscate is not None:
        return lemniscate.a * math.tau / lemniscate.period * math.sqrt(2.0)
    if waypoints is not None:
        return waypoints.speed
    if segments:
        return max(abs(s.u) for s in segments)
    return abs(u or 0.0)
