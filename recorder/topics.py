"""What each channel of a log holds: wire keys and their message models, derived topics.

Topic names. A wire message is written on the channel named by its key *relative to the
run's root* (``robot/1/state`` for ``swarm/<run_id>/robot/1/state``), so a log can be replayed
under another run id; the root is in the file's metadata. Channels the recorder derives
start with ``/`` (``/tf``, ``/plot/distances``, ...): a Zenoh key never starts with ``/``, so a
derived topic can never collide with a wire key, whatever somebody publishes.

Every channel is JSON (``json`` message encoding) with a JSON schema (``jsonschema`` schema
encoding): the wire models' own ``model_json_schema()``, the recorder's models' likewise, and
the Foxglove well-known schemas (:mod:`recorder.foxglove`).
"""

from __future__ import annotations

import json
import re
from typing import Any

from pydantic import BaseModel, ConfigDict

from swarm.messages import (
    AgentStatus,
    Event,
    LeaderRef,
    Message,
    Pose,
    RobotState,
    WheelCommand,
    WorldClock,
)

__all__ = [
    "DERIVED_PREFIX",
    "Malformed",
    "Membership",
    "NeighbourSet",
    "is_derived",
    "model_for",
    "model_schema",
    "schema_bytes",
    "schema_name",
]

DERIVED_PREFIX = "/"

_INT = r"-?\d+"
_SHAPES: list[tuple[re.Pattern[str], type[Message]]] = [
    (re.compile(rf"robot/{_INT}/state"), RobotState),
    (re.compile(rf"robot/{_INT}/cmd"), WheelCommand),
    (re.compile(rf"pose/{_INT}/{_INT}/{_INT}"), Pose),
    (re.compile(rf"leader/{_INT}/ref"), LeaderRef),
    (re.compile(r"world/clock"), WorldClock),
    (re.compile(rf"status/agent/{_INT}"), AgentStatus),
    (re.compile(rf"event/[^/]+/{_INT}"), Event),
]


def model_for(topic: str) -> type[Message] | None:
    """The wire model a key (relative to the run root) carries, from the key's shape alone."""
    for pattern, model in _SHAPES:
        if pattern.fullmatch(topic):
            return model
    return None


def is_derived(topic: str) -> bool:
    return topic.startswith(DERIVED_PREFIX)


class _Record(BaseModel):
    """A message the recorder itself writes (never on the wire)."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class NeighbourSet(_Record):
    """Agent i's N_i at tick k, as its WheelCommand reported it."""

    id: int
    tick: int
    t: float
    neighbours: list[int]
    count: int


class Malformed(_Record):
    """A payload on a known key that is not the message the key promises."""

    key: str
    """Key relative to the run root."""
    t: float
    """Latest sim time seen when it arrived (lockstep) or wall time (realtime), s."""
    error: str
    size: int
    payload: str
    """The first bytes, decoded as UTF-8 with replacement characters."""
    count: int
    """Malformed payloads so far in this recording, this one included."""


class Membership(_Record):
    """A liveliness token appeared (alive) or went away: a role joined or left the run."""

    key: str
    role: str
    id: str
    alive: bool
    t: float


def schema_name(model: type[BaseModel]) -> str:
    return f"swarm.{model.__name__}"


def model_schema(model: type[BaseModel]) -> dict[str, Any]:
    schema = model.model_json_schema()
    schema["title"] = schema_name(model)
    return schema


def schema_bytes(schema: dict[str, Any]) -> bytes:
    return json.dumps(schema, sort_keys=True, separators=(",", ":")).encode()
