"""The config's ``[safety]`` table: the barrier-certificate safety filter, off when absent.

Between any controller's (u, ω) and the wheel command, robot i keeps its half of the barrier
constraint of every neighbour it senses (:mod:`swarm.law.safety`, which states the maths):

- ``radius`` — how close two robots' centres may come (the config's length unit);
- ``projection`` — the distance d ahead of the wheel axle of the point the constraints are
  written on (default: a quarter of the axle length); the centres' distance is kept by
  keeping the projected points ``radius + 2 projection`` apart;
- ``gain`` — γ of the barrier condition dh/dt ≥ -γ h (1/s): how fast a pair may close in on
  the safety distance (smaller: brakes earlier).

``[ros2] require_safety`` (a lab that mandates a filter on real robots) refuses a config with
real robots and no ``[safety]``: :func:`safety_problems`.
"""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from swarm.config.obstacles import ObstacleConfig, gap
from swarm.wire.messages import LIMIT

__all__ = ["SafetyConfig", "reach", "safety_problems", "start_margins", "top_speed"]

_NonNegative = Annotated[float, Field(ge=0, le=LIMIT, allow_inf_nan=False, strict=True)]
_Positive = Annotated[float, Field(gt=0, le=LIMIT, allow_inf_nan=False, strict=True)]


class SafetyConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    radius: _NonNegative
    """The closest two robots' centres may come (config length unit)."""
    projection: _Positive | None = None
    """d: how far ahead of the wheel axle the constrained point is (config length unit);
    None: a quarter of the axle length."""
    gain: _Positive = 10.0
    """γ of dh/dt ≥ -γ h (1/s)."""

    def distance(self, axle_length: float) -> float:
        """The projection distance d, for robots of this axle length."""
        return axle_length / 4 if self.projection is None else self.projection


def top_speed(v_max: float, kappa: float) -> float:
    """z_max = v_max max(1, 1/κ): the largest ‖z‖, z = (u, d ω), within the four wheel rows
    |z_1 ± κ z_2| ≤ v_max (the farthest of their rhombus' corners (±v_max, 0), (0, ±v_max/κ)):
    the top speed of the filter's projected point."""
    return v_max * max(1.0, 1.0 / kappa)


def reach(radius: float, d: float, gain: float, v_max: float, kappa: float) -> float:
    """The centres' distance beyond which a neighbour's constraint cannot bind: the filter
    looks no farther (:func:`swarm.law.safety.barrier_row`). With D the projected points'
    distance, the half constraint's bound γ/2 (D² - (radius + 2d)²) is at least what any
    command within the wheel limits asks, 2 D z_max with z_max = v_max max(1, 1/κ), once
    D ≥ D* = 2 z_max/γ + sqrt((2 z_max/γ)² + (radius + 2d)²); the centres are then D* + 2d."""
    z_max = top_speed(v_max, kappa)
    lead = 2 * z_max / gain
    return lead + math.sqrt(lead * lead + (radius + 2 * d) ** 2) + 2 * d


def start_margins(s: SafetyConfig | None, axle_length: float,
                  starts: list[tuple[str, tuple[float, float, float]]],
                  obstacles: list[ObstacleConfig]) -> list[str]:
    """A robot starting with its projected point inside an obstacle's margin, one line each:
    its row is then broken at the first tick (h_io < 0, :mod:`swarm.law.safety`), and a robot
    that cannot back out of it fast enough stops there for good (the obstacle never moves
    away). Outside every margin, standing still keeps every row. ``starts``: (where, pose)."""
    if s is None:
        return []
    d = s.distance(axle_length)
    problems = []
    for where, (x, y, th) in starts:
        px, py = x - d * math.sin(th), y + d * math.cos(th)
        for k, ob in enumerate(obstacles):
            if (ob.center is None) == (ob.ends is None):
                continue  # of no shape or two: obstacle_problems says so
            if gap(px, py, ob.segment) < ob.radius + s.radius + d:
                problems.append(
                    f"{where}.start: the centre {gap(x, y, ob.segment) - ob.radius:g} from "
                    f"obstacles[{k}]'s surface puts the point {d:g} ahead of it within "
                    f"safety.radius + projection = {s.radius:g} + {d:g} of that surface, where "
                    "the safety filter may stop the robot for good: start it farther away")
    return problems


def safety_problems(s: SafetyConfig | None, *, r_d: float, R_s: float, axle_length: float,
                    v_max: float, period: float, close_starts: list[tuple[int, int, float]],
                    ids: list[int], real_robots: list[int], require: bool) -> list[str]:
    """What the filter needs of the rest of the config, one line per problem.
    ``period``: the time a command is held (run.dt in lockstep, a control period in
    realtime); ``close_starts``: (a, b, d) of the robots (list indices) starting within
    ``radius``; ``real_robots``: the robots driven over ROS 2; ``require``:
    ``[ros2] require_safety``."""
    if s is None:
        if require and real_robots:
            return [f"ros2.require_safety: robots {real_robots} are real (ROS 2) and this "
                    "config has no [safety] table: add one (e.g. [safety] radius = ...)"]
        return []
    problems = []
    d = s.distance(axle_length)
    if not s.radius + 2 * d < r_d:
        problems.append(f"safety.radius: radius + 2 projection = {s.radius:g} + 2 x {d:g} must "
                        f"be below potential.r_d = {r_d:g} (the formation would push robots "
                        "into the filter)")
    far = reach(s.radius, d, s.gain, v_max, axle_length / (2 * d))
    if not far < R_s:
        problems.append(f"safety.gain: at {s.gain:g} 1/s a neighbour {far:.4g} away may need "
                        f"braking, beyond what a robot senses (potential.R_s = {R_s:g}): "
                        "raise the gain")
    if not s.gain * period < 1:
        # A held command lets h fall by about γ T h over the period: at γ T ≥ 1 a pair can
        # close the whole margin between two commands.
        problems.append(f"safety.gain: {s.gain:g} 1/s with commands held {period:g} s "
                        f"(gain x period = {s.gain * period:.3g}) lets a pair close the whole "
                        "safety margin between two commands: keep it below 1 / period")
    for a, b, dist in close_starts:
        problems.append(f"robots[{a}].start, robots[{b}].start: robots {ids[a]} and {ids[b]} "
                        f"start {dist:g} apart, not farther than safety.radius = {s.radius:g}")
    return problems
