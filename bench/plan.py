"""What a bare-baseline process knows of its run: derived by the harness from the validated
config (:func:`bench.harness.bare_plan`), read by :mod:`bench.bare` with the standard library
alone, so the baseline neither parses the TOML nor repeats the config's defaults."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

__all__ = ["ECHO_ALIVE", "ECHO_BACK", "ECHO_PING", "HANDOFFS", "LOWLATENCY", "BarePlan"]

LOWLATENCY: dict[str, Any] = {"transport/unicast/lowlatency": True,
                              "transport/unicast/qos/enabled": False}
"""Zenoh's low-latency unicast transport (no batching queues; needs QoS off): a pure config
change, as a config's ``[zenoh]`` table sets it for ``swarm up`` (and ``--lowlatency`` for
the baseline); every session of a run must agree."""

ECHO_PING, ECHO_BACK, ECHO_ALIVE = "bench/echo/ping", "bench/echo/back", "bench/echo/alive"
"""The keys of ``bench.bare echo``, the round-trip probe of :mod:`bench.micro`."""
HANDOFFS = ("indirect", "direct", "channel", "callback")
"""How the echo hands a received message to the code that answers (see ``bench.bare``)."""


@dataclass(frozen=True)
class BarePlan:
    ids: list[int]
    starts: dict[int, tuple[float, float, float]]
    dt: float
    steps: int
    lockstep: bool
    R_s: float
    v_max: float
    """The largest linear speed the wheel limit allows (``cfg.robot.max_speed``)."""
    cell_size: float
    """``swarm.wire.keys.cell_size(R_s, v_max, dt)``."""
    deadline: float
    time_scale: float
    control_rate: float
    peer_timeout: float

    def dump(self, path: Path) -> Path:
        path.write_text(json.dumps(asdict(self)))
        return path

    @classmethod
    def load(cls, path: str | Path) -> BarePlan:
        raw = json.loads(Path(path).read_text())
        starts = {int(i): (float(s[0]), float(s[1]), float(s[2]))
                  for i, s in raw.pop("starts").items()}
        return cls(starts=starts, **raw)
