"""The config's ``[[obstacles]]`` tables and its ``[avoidance]`` table: static obstacles in the
field, in the config's frame and length unit, and the gains of the law's obstacle term.

An obstacle is a disc (``center``, ``radius``) or a wall (``ends``, the segment between two
points, ``radius`` its half-thickness): both are the points within ``radius`` of a segment
(a disc's has one point). Give a radius that includes the robots' own size: the law keeps a
robot's *centre* out (:mod:`swarm.law.obstacles`), and the world reports a contact when a
robot's centre is inside one. Every role knows the obstacles from the checked config; none
travels on the wire.
"""

from __future__ import annotations

import itertools
import math
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from swarm.wire.messages import LIMIT

__all__ = ["AvoidanceConfig", "ObstacleConfig", "gap", "obstacle_problems", "outline"]

_Positive = Annotated[float, Field(gt=0, le=LIMIT, allow_inf_nan=False, strict=True)]
_Finite = Annotated[float, Field(ge=-LIMIT, le=LIMIT, allow_inf_nan=False, strict=True)]
_NonNegative = Annotated[float, Field(ge=0, le=LIMIT, allow_inf_nan=False, strict=True)]
_Point = tuple[_Finite, _Finite]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ObstacleConfig(_Model):
    """A disc (``center``) or a wall (``ends``), ``radius`` around it."""

    center: _Point | None = None
    ends: tuple[_Point, _Point] | None = None
    radius: _Positive

    @property
    def segment(self) -> tuple[float, float, float, float]:
        """(ax, ay, bx, by): the segment the obstacle is ``radius`` around."""
        if self.ends is not None:
            (ax, ay), (bx, by) = self.ends
        elif self.center is not None:
            (ax, ay) = (bx, by) = self.center
        else:
            raise ValueError("an obstacle of no shape (obstacle_problems refuses it)")
        return float(ax), float(ay), float(bx), float(by)


class AvoidanceConfig(_Model):
    """The obstacle term added to ∇V_i (:mod:`swarm.law.obstacles`): eq. (29)'s J' with its
    barrier at ``clearance`` from the obstacle's surface and its zero at ``reach``, times
    ``gain``; nothing from an obstacle farther than ``reach``."""

    gain: _Positive = 1.0
    """The term's weight against the pair terms of eq. (4) (1: an obstacle pushes as a
    peer as close does)."""
    reach: _Positive | None = None
    """Distance from the surface where the push ends (default r_d); at most R_s, since an
    agent reacts to what is within R_s."""
    clearance: _NonNegative = 0.0
    """Distance from the surface of the term's barrier (where it would be infinite)."""

    def reach_with(self, r_d: float) -> float:
        """``reach``, or its default r_d."""
        return self.reach if self.reach is not None else r_d


def gap(px: float, py: float, seg: tuple[float, float, float, float]) -> float:
    """Distance from (px, py) to the segment ``seg``."""
    ax, ay, bx, by = seg
    dx, dy = bx - ax, by - ay
    den = dx * dx + dy * dy
    s = 0.0 if den == 0.0 else min(max(((px - ax) * dx + (py - ay) * dy) / den, 0.0), 1.0)
    return math.dist((px, py), (ax + s * dx, ay + s * dy))


def outline(ob: ObstacleConfig, points: int = 32) -> list[tuple[float, float]]:
    """The obstacle's boundary as a closed polygon (first point repeated), for drawing: a
    circle, or a wall's two half circles joined by its sides."""
    ax, ay, bx, by = ob.segment
    along = math.atan2(by - ay, bx - ax) if (ax, ay) != (bx, by) else 0.0
    half = points // 2
    out = []
    for (cx, cy), start in (((bx, by), along - math.pi / 2), ((ax, ay), along + math.pi / 2)):
        for k in range(half + 1):
            a = start + math.pi * k / half
            out.append((cx + ob.radius * math.cos(a), cy + ob.radius * math.sin(a)))
    return [*out, out[0]]


def _segments_gap(p: tuple[float, float, float, float], q: tuple[float, float, float, float]
                  ) -> float:
    """Distance between two segments: 0 where they cross, else the nearest endpoint's."""
    def side(ax: float, ay: float, bx: float, by: float, cx: float, cy: float) -> float:
        return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)

    a = side(*p, *q[:2]), side(*p, *q[2:])
    b = side(*q, *p[:2]), side(*q, *p[2:])
    if a[0] * a[1] < 0 and b[0] * b[1] < 0:
        return 0.0
    return min(gap(*p[:2], q), gap(*p[2:], q), gap(*q[:2], p), gap(*q[2:], p))


def obstacle_problems(obstacles: list[ObstacleConfig], avoidance: AvoidanceConfig,
                      starts: list[tuple[str, tuple[float, float]]], r_d: float, R_s: float
                      ) -> list[str]:
    """One line per problem: an obstacle given as neither or both shapes, two that overlap,
    a robot or leader starting inside one, gains the law cannot use."""
    problems = []
    for k, ob in enumerate(obstacles):
        if (ob.center is None) == (ob.ends is None):
            problems.append(f"obstacles[{k}]: give center (a disc) or ends (a wall), not "
                            f"{'both' if ob.center is not None else 'neither'}")
    if problems:
        return problems
    for (ka, a), (kb, b) in itertools.combinations(enumerate(obstacles), 2):
        d = _segments_gap(a.segment, b.segment)
        if d < a.radius + b.radius:
            problems.append(f"obstacles[{ka}], obstacles[{kb}]: they overlap (their cores are "
                            f"{d:g} apart, their radii {a.radius:g} + {b.radius:g}); make one "
                            "obstacle of them or move them apart")
    for where, (x, y) in starts:
        for k, ob in enumerate(obstacles):
            d = gap(x, y, ob.segment)
            if d <= ob.radius:
                problems.append(f"{where}.start: ({x:g}, {y:g}) is inside obstacles[{k}] "
                                f"({ob.radius - d:g} from its surface)")
    reach = avoidance.reach_with(r_d)
    if reach > R_s:
        problems.append(f"avoidance.reach: {reach:g} is beyond potential.R_s = {R_s:g}: an agent "
                        "reacts only to what is within R_s")
    if not avoidance.clearance < reach:
        problems.append(f"avoidance.clearance: {avoidance.clearance:g} must be < reach "
                        f"({reach:g})")
    return problems
