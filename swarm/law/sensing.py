"""Sensing realism (``[realism]`` pose_rate, pose_latency, pose_sigma, heading_sigma,
outliers): the pose robot i is told at tick k, which eqs. (4)-(7) and (16)-(18) are
evaluated at (by it, and by its peers once it publishes it).

A tracking system takes frame f at f / pose_rate (every tick without a rate); it reaches the
robots ``pose_latency`` s later, so tick k shows the newest frame that has arrived (the first
frame until one has), the true pose of the last tick at or before the frame's instant plus
that frame's noise (:func:`sensed_pose`, the one spelling, in plain floats: the world, ``swarm
sim --exact`` and the compiled fast sim call it). The schedule and the noise are drawn once
per run from ``run.seed`` (:class:`Readings`), the same arrays for every path.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from swarm.config.model import Config
from swarm.law.actuation import zigzag

__all__ = ["Readings", "readings", "sensed_pose"]

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

NOISE_STREAM, OUTLIER_STREAM = 1, 2
"""The streams of ``run.seed`` the frames' noise and their outliers draw from."""
_EPS = 1e-9
"""Slack of the schedule's floors, so that a frame due exactly at a tick (0.1 s at dt 0.01)
counts as arrived whatever the decimal numbers' binary rounding."""


def sensed_pose(x: float, y: float, th: float, nx: float, ny: float, nth: float
                ) -> tuple[float, float, float]:
    """The reading of a true pose (x, y, θ) with a frame's noise (n_x, n_y, n_θ) added
    (θ unwrapped, like the world's)."""
    return x + nx, y + ny, th + nth


class Readings(NamedTuple):
    """Which truth each tick's reading shows, and the noise of every frame (a named tuple,
    which the compiled loop takes as it is)."""

    senses: bool
    """Whether a reading is anything but the true pose of its tick (``[realism]``)."""
    source: I64
    """(steps + 1,): the tick whose true pose tick k's reading shows (≤ k)."""
    frame: I64
    """(steps + 1,): the frame tick k's reading is."""
    noise: F64
    """(frames, N, 3): each frame's (n_x, n_y, n_θ) per robot, in id order."""

    @property
    def depth(self) -> int:
        """How many ticks back a reading reaches, plus one: the truth a plant must keep."""
        return int(np.max(np.arange(len(self.source)) - self.source)) + 1


def readings(cfg: Config) -> Readings:
    """The run's :class:`Readings` (each tick its own truth, and no noise drawn, when
    nothing senses)."""
    r, dt, n = cfg.realism, cfg.run.dt, len(cfg.robots)
    k = np.arange(cfg.steps + 1)
    if not r.senses:
        return Readings(False, k, k, np.zeros((0, n, 3)))
    rate = 1.0 / dt if r.pose_rate is None else r.pose_rate
    frame = np.maximum(np.floor((k * dt - r.pose_latency) * rate + _EPS), 0).astype(np.int64)
    source = np.minimum(np.floor(frame / (rate * dt) + _EPS).astype(np.int64), k)
    frames = int(frame[-1]) + 1
    seed = zigzag(cfg.run.seed)
    z = np.random.default_rng([seed, NOISE_STREAM]).standard_normal((frames, n, 3))
    out = np.random.default_rng([seed, OUTLIER_STREAM]).random((frames, n)) < r.outlier_rate
    sigma_xy = np.where(out, r.outlier_sigma, r.pose_sigma)
    noise = z * np.stack([sigma_xy, sigma_xy, np.full((frames, n), r.heading_sigma)], axis=-1)
    return Readings(True, source, frame, noise)

