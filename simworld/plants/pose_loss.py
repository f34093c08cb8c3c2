"""When a real robot's pose is lost: motion capture's brief dropouts, odometry's silence.

A motion-capture system loses a rigid body whenever too few of its markers are seen (an arm,
another robot, the robot's own mast in the way), typically for 100-300 ms. ``vrpn_mocap``
publishes a pose for each report its VRPN server sends, so a body the server does not report
gets no pose until it is seen again. At 100-240 Hz a dropout is tens of frames:
:func:`loss_after` calls the pose lost after :data:`LOSS_FRAMES` of the stream's own frame
interval, so the robot is stopped within a tick of that and driven again at its first
plausible pose back. Odometry (a base's own, at 20-50 Hz over Wi-Fi) is lost only after
``realtime.cmd_timeout``, as a command is. Not detected: a driver that repeats a lost body's
last pose (it looks tracked).
"""

from __future__ import annotations

import statistics
from collections import deque

__all__ = ["LOSS_FLOOR", "LOSS_FRAMES", "FrameIntervals", "loss_after"]

LOSS_FRAMES = 3
"""Frames missed in a row that make a motion-capture pose lost."""
LOSS_FLOOR = 0.04
"""Seconds: never sooner. A gap shorter is the delivery jitter of a loaded host (Zenoh's and
the scheduler's), not a lost body."""
_KEPT = 16
"""Intervals kept per robot; their median is the stream's interval (a dropout's one long
gap does not move it)."""


class FrameIntervals:
    """Each robot's pose stream: the arrival times' recent intervals (the caller locks)."""

    def __init__(self) -> None:
        self._last: dict[int, float] = {}
        self._gaps: dict[int, deque[float]] = {}

    def arrived(self, robot: int, t: float) -> None:
        """A pose of ``robot`` arrived at ``t`` (monotonic s)."""
        before = self._last.get(robot)
        self._last[robot] = t
        if before is not None:
            self._gaps.setdefault(robot, deque(maxlen=_KEPT)).append(t - before)

    def typical(self, robot: int) -> float | None:
        """The median interval of ``robot``'s stream (s); None before its second pose."""
        gaps = self._gaps.get(robot)
        return statistics.median(gaps) if gaps else None


def loss_after(interval: float | None, mocap: bool, cmd_timeout: float) -> float:
    """Seconds without a pose after which a robot's pose is lost: :data:`LOSS_FRAMES` frames
    of a motion-capture stream of ``interval`` (at least :data:`LOSS_FLOOR`), never later
    than ``cmd_timeout`` (which is the limit for odometry, and before a stream's interval is
    known)."""
    if not mocap or interval is None:
        return cmd_timeout
    return min(cmd_timeout, max(LOSS_FRAMES * interval, LOSS_FLOOR))
