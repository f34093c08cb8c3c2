"""The config's frame and a ROS 2 robot's: positions, headings and speeds across them.

The config's frame is the paper's: lengths in the config's unit, θ = 0 along +y, heading
vector R(θ) = [−sin θ, cos θ] (eq. (1)), so a heading θ is the standard angle θ + π/2. A ROS 2
pose (REP 103) is in metres with yaw = 0 along +x. The config's origin lies at ``origin =
(x0, y0, φ0)`` of the robots' frame (metres, and the angle of the config's +x axis there):

    p_ros = (x0, y0) + m R_φ0 p,    yaw = θ + π/2 + φ0,

with m metres per config unit and R_φ the rotation by φ. A yaw rate is a θ rate (φ0 is
constant) and a speed scales by m. For odometry that starts where a robot is switched on
(``frame = "start"``) each robot gets its own origin: the one that maps its config start
to the pose (0, 0, 0). Pure, plain floats.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from swarm.law.control import wrap

__all__ = ["FrameMap"]


class FrameMap(NamedTuple):
    x0: float
    y0: float
    phi0: float
    metres_per_unit: float

    @classmethod
    def at_start(cls, start: tuple[float, float, float], metres_per_unit: float) -> FrameMap:
        """The map under which the config pose ``start`` is the ROS 2 pose (0, 0, 0)."""
        x, y, th = start
        phi = wrap(-th - math.pi / 2)
        c, s = math.cos(phi), math.sin(phi)
        m = metres_per_unit
        return cls(-m * (c * x - s * y), -m * (s * x + c * y), phi, m)

    def to_config(self, x: float, y: float, yaw: float) -> tuple[float, float, float]:
        """A ROS 2 pose (m, m, rad) as a config pose (unit, unit, θ)."""
        dx, dy = x - self.x0, y - self.y0
        c, s, m = math.cos(self.phi0), math.sin(self.phi0), self.metres_per_unit
        return (c * dx + s * dy) / m, (-s * dx + c * dy) / m, wrap(yaw - math.pi / 2 - self.phi0)

    def to_ros(self, x: float, y: float, theta: float) -> tuple[float, float, float]:
        """A config pose as a ROS 2 pose: the inverse of :meth:`to_config`."""
        c, s, m = math.cos(self.phi0), math.sin(self.phi0), self.metres_per_unit
        return (self.x0 + m * (c * x - s * y), self.y0 + m * (s * x + c * y),
                wrap(theta + math.pi / 2 + self.phi0))
