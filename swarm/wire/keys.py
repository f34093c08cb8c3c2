"""The run's key space: builders, the parser, and which message each key carries.

Every Zenoh key of a run lives under ``swarm/<run_id>/``; a *topic* is a key relative to that
root (``robot/1/state``), which is also the name of its channel in a log. This module is the
only place that spells a key: roles build them with :class:`Keys`, and everything that reads
keys (the recorder, the log tools, the launcher) parses them with :func:`parse`.

======================  =================  ==========================================
topic                   message            published by
======================  =================  ==========================================
robot/<i>/state         RobotState         world -> agent i
robot/<i>/cmd           WheelCommand       agent i -> world
robot/<i>/truth         TruePose           world -> the log ([realism] runs)
pose/<cx>/<cy>/<i>      Pose               agent i -> peers, under its spatial cell
leader/<l>/ref          LeaderRef          leader -> the follower of leader l
world/clock             WorldClock         world -> everyone
status/agent/<i>        AgentStatus        agent i -> observers
event/<role>/<id>       Event              any role -> observers
alive/<role>/<id>       (liveliness)       every role's membership token
======================  =================  ==========================================
"""

from __future__ import annotations

import functools
import re
import secrets
from dataclasses import dataclass
from enum import StrEnum

from swarm.wire.messages import (
    AgentStatus,
    Event,
    LeaderRef,
    Message,
    Pose,
    RobotState,
    TruePose,
    WheelCommand,
    WorldClock,
)

__all__ = [
    "TICK_KINDS",
    "TOPICS",
    "Key",
    "Keys",
    "Kind",
    "model_for",
    "new_run_id",
    "parse",
    "run_id_problem",
]

Cell = tuple[int, int]
"""A pose cell (:mod:`swarm.wire.cells`)."""


def new_run_id() -> str:
    return secrets.token_hex(4)


_RUN_ID = re.compile(r"[^/*$?#]+")


def run_id_problem(run_id: str) -> str | None:
    """Why ``run_id`` cannot name a run (None if it can): it must be one key chunk with no
    wildcard, so ``swarm/<run_id>/**`` and the access rules stay inside the run, and it names
    a directory (``runs/<config>-<run_id>``)."""
    if _RUN_ID.fullmatch(run_id):
        return None
    return f"run id {run_id!r}: must be one key chunk (not empty; no '/', '*', '$', '?', '#')"


class Kind(StrEnum):
    """What a topic is, by its shape."""

    STATE = "state"
    CMD = "cmd"
    TRUTH = "truth"
    POSE = "pose"
    REF = "ref"
    CLOCK = "clock"
    STATUS = "status"
    EVENT = "event"
    ALIVE = "alive"


_INT = r"(-?\d+)"
_SHAPES: dict[Kind, re.Pattern[str]] = {
    Kind.STATE: re.compile(rf"robot/{_INT}/state"),
    Kind.CMD: re.compile(rf"robot/{_INT}/cmd"),
    Kind.TRUTH: re.compile(rf"robot/{_INT}/truth"),
    Kind.POSE: re.compile(rf"pose/{_INT}/{_INT}/{_INT}"),
    Kind.REF: re.compile(rf"leader/{_INT}/ref"),
    Kind.CLOCK: re.compile(r"world/clock"),
    Kind.STATUS: re.compile(rf"status/agent/{_INT}"),
    Kind.EVENT: re.compile(rf"event/([^/]+)/{_INT}"),
    Kind.ALIVE: re.compile(rf"alive/([^/]+)/{_INT}"),
}
_MODELS: dict[Kind, type[Message]] = {
    Kind.STATE: RobotState,
    Kind.CMD: WheelCommand,
    Kind.TRUTH: TruePose,
    Kind.POSE: Pose,
    Kind.REF: LeaderRef,
    Kind.CLOCK: WorldClock,
    Kind.STATUS: AgentStatus,
    Kind.EVENT: Event,
}

TICK_KINDS = frozenset({Kind.STATE, Kind.CMD, Kind.TRUTH, Kind.POSE, Kind.REF, Kind.CLOCK})
"""The kinds one lockstep tick exchanges (what ``swarm replay --verify`` reads)."""


@dataclass(frozen=True)
class Key:
    """A parsed topic: its kind, the id it names (robot, leader or role instance), the role
    (events and tokens) and the cell (poses)."""

    kind: Kind
    id: int | None = None
    role: str | None = None
    cell: Cell | None = None

    @property
    def model(self) -> type[Message] | None:
        """The message this topic carries (None for liveliness tokens)."""
        return _MODELS.get(self.kind)


@functools.lru_cache(maxsize=65536)
def parse(topic: str) -> Key | None:
    """The :class:`Key` of a topic (relative to the run root), None for an unknown shape.

    Cached: a run's topics repeat every tick, and this is on every message's receive path."""
    for kind, pattern in _SHAPES.items():
        m = pattern.fullmatch(topic)
        if m is None:
            continue
        g = m.groups()
        if kind is Kind.POSE:
            return Key(kind, int(g[2]), cell=(int(g[0]), int(g[1])))
        if kind in (Kind.EVENT, Kind.ALIVE):
            return Key(kind, int(g[1]), role=g[0])
        return Key(kind, int(g[0]) if g else None)
    return None


def model_for(topic: str) -> type[Message] | None:
    """The wire model a topic carries, from the topic's shape alone."""
    key = parse(topic)
    return None if key is None else key.model


class Keys:
    """Key builders for one run id (``Keys(run_id)``), or for topics (:data:`TOPICS`)."""

    def __init__(self, run_id: str) -> None:
        self.run_id = run_id
        self.root = f"swarm/{run_id}" if run_id else ""
        self._prefix = f"{self.root}/" if run_id else ""

    def _k(self, topic: str) -> str:
        return self._prefix + topic

    def key(self, topic: str) -> str:
        """The full key of a topic of this run (a log's channel, replayed)."""
        return self._k(topic)

    def topic(self, key: str) -> str:
        """The topic of a key of this run (the key relative to the root)."""
        return str(key).removeprefix(self._prefix)

    def parse(self, key: str) -> Key | None:
        """:func:`parse` of a full key of this run."""
        return parse(self.topic(key))

    @property
    def everything(self) -> str:
        return self._k("**")

    def state(self, i: int | str) -> str:
        return self._k(f"robot/{i}/state")

    def cmd(self, i: int | str) -> str:
        return self._k(f"robot/{i}/cmd")

    def truth(self, i: int | str) -> str:
        return self._k(f"robot/{i}/truth")

    def pose(self, cell: Cell | tuple[str, str], i: int | str) -> str:
        return self._k(f"pose/{cell[0]}/{cell[1]}/{i}")

    def pose_cell(self, cell: Cell) -> str:
        """Every robot's pose in one cell: what an agent subscribes to, cell by cell."""
        return self.pose(cell, "*")

    @property
    def all_poses(self) -> str:
        return self._k("pose/*/*/*")

    def poses_of(self, i: int | str) -> str:
        """Robot ``i``'s pose in any cell (what agent i may publish)."""
        return self.pose(("*", "*"), i)

    def ref(self, leader: int | str) -> str:
        return self._k(f"leader/{leader}/ref")

    @property
    def clock(self) -> str:
        return self._k("world/clock")

    def status(self, i: int | str) -> str:
        return self._k(f"status/agent/{i}")

    def event(self, role: str, i: int | str) -> str:
        return self._k(f"event/{role}/{i}")

    @property
    def all_events(self) -> str:
        return self._k("event/**")

    def alive(self, role: str, i: int | str) -> str:
        return self._k(f"alive/{role}/{i}")

    def alive_all(self, role: str = "*") -> str:
        """Every liveliness token of ``role`` (of every role by default)."""
        return self._k(f"alive/{role}/*")

    @property
    def all_alive(self) -> str:
        """Everything under ``alive/`` (what a watcher's access rule covers)."""
        return self._k("alive/**")


TOPICS = Keys("")
"""Builders for topics: keys relative to the run root (log channels, synthetic runs)."""
