"""What a ``[realism]`` run's log says its sensing did: each frame's error (the reading the
robot was told against the world's true pose of the tick it shows) and each reading's age,
from the logged ``RobotState`` and ``TruePose`` messages alone."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from swarm.wire.messages import Message, RobotState, TruePose

__all__ = ["Sensed", "format_sensed", "sensed_errors"]

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class Sensed:
    errors: F64
    """(frames, 3): reading - truth (x, y, θ) of each frame of each robot, once."""
    ticks: F64
    """The tick of every reading."""
    ages: F64
    """Ticks from the truth each reading shows to its tick."""


def sensed_errors(messages: Iterable[Message]) -> Sensed | None:
    """The log's frames and readings (None: it holds no true poses)."""
    states: dict[tuple[int, int], RobotState] = {}
    truth: dict[tuple[int, int], TruePose] = {}
    for m in messages:
        if isinstance(m, RobotState):
            states[(m.id, m.tick)] = m
        elif isinstance(m, TruePose):
            truth[(m.id, m.tick)] = m
    if not truth:
        return None
    frames: dict[tuple[int, int], tuple[float, float, float]] = {}
    ticks, ages = [], []
    for (i, k), st in states.items():
        now = truth.get((i, k))
        seen = None if now is None else truth.get((i, now.source))
        if now is None or seen is None:
            continue
        frames[(i, now.source)] = (st.x - seen.x, st.y - seen.y, st.theta - seen.theta)
        ticks.append(k)
        ages.append(k - now.source)
    return Sensed(np.array(list(frames.values())).reshape(-1, 3), np.array(ticks, dtype=float),
                  np.array(ages, dtype=float))


def format_sensed(s: Sensed, dt: float, unit: str) -> list[str]:
    """The lines ``swarm log info`` prints of it."""
    e = s.errors
    if not len(e):
        return []
    sx, sy, sth = e.std(axis=0).tolist()
    return [f"sensing (readings against the world's true poses, {len(e):,} frames): error sd "
            f"x {sx:.3g}, y {sy:.3g} {unit}, theta {sth:.3g} rad; largest position error "
            f"{float(np.hypot(e[:, 0], e[:, 1]).max()):.3g} {unit}; reading age "
            f"{s.ages.min() * dt * 1e3:.0f} to {s.ages.max() * dt * 1e3:.0f} ms"]
