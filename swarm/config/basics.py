"""The config's vocabulary below its tables: the length units, a run's limits, its time modes,
and the error every check raises (one line per problem)."""

from __future__ import annotations

from enum import StrEnum

__all__ = ["MAX_ID", "MAX_TICKS", "ConfigError", "Mode", "metres_per_unit"]

_METRES = {"m": 1.0, "metre": 1.0, "meter": 1.0, "metres": 1.0, "meters": 1.0,
           "cm": 0.01, "centimetre": 0.01, "centimeter": 0.01, "centimetres": 0.01,
           "centimeters": 0.01, "mm": 0.001, "millimetre": 0.001, "millimeter": 0.001,
           "millimetres": 0.001, "millimeters": 0.001, "um": 1e-6, "µm": 1e-6, "km": 1000.0,
           "dm": 0.1, "in": 0.0254, "inch": 0.0254, "inches": 0.0254, "ft": 0.3048,
           "foot": 0.3048, "feet": 0.3048}


def metres_per_unit(unit: str) -> float | None:
    """How many metres one ``unit`` is (``cm`` → 0.01); None for a unit it does not know."""
    return _METRES.get(unit.strip().lower())


MAX_TICKS = 10_000_000
"""The most ticks a run may have (run.duration / run.dt): a day at dt = 0.01 s, 1.2 GB of
trajectory for three robots, hours of a lockstep run. A config beyond it is a typo."""
MAX_ID = 2**31 - 1
"""The largest robot or leader id: an int32, so every id fits the wire (msgspec's int64),
the trajectory's arrays and a JSON number in a browser (2^53) with room to spare."""


class ConfigError(Exception):
    """A config that cannot be run; ``problems`` holds one line per problem."""

    def __init__(self, problems: list[str]) -> None:
        super().__init__("\n".join(problems))
        self.problems = problems


class Mode(StrEnum):
    LOCKSTEP = "lockstep"
    REALTIME = "realtime"
