"""The run's key space: builders, the parser, and which message each key carries.

Every Zenoh key of a run lives under ``swarm/<run_id>/``; a *topic* is a key relative to that
root (``robot/1/state``), which is also the name of its channel in a log. This module is the
only place that spells a key: roles build them with :class:`Keys`, and everything that reads
keys (the recorder, the log tools, the launcher) parses them with :func:`parse`.

:data:`ROUTES` is the one table of which role publishes each topic and which roles hear it
(and which of its keys: :class:`Reach`); the router's access rules (:func:`bus.access.acl`),
the publishers of the config's whole-run network faults
(:meth:`swarm.config.model.Config.seam_faults`) and the table below are derived from it.
Every role also declares its liveliness token ``alive/<role>/<id>``, and the recorder (and
the live view) hears every topic.

"""

from __future__ import annotations

import functools
import re
import secrets
from collections.abc import Callable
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
    "EVERY_ROLE",
    "RECORDER",
    "ROLES",
    "ROUTES",
    "TICK_KINDS",
    "TOPICS",
    "Key",
    "Keys",
    "Kind",
    "Member",
    "Names",
    "Reach",
    "Route",
    "model_for",
    "new_run_id",
    "parse",
    "route_of",
    "run_id_problem",
]

Cell = tuple[int, int]
"""A pose cell (:mod:`swarm.wire.cells`)."""

Member = tuple[str, int]
"""A role instance: (role name, id), as in its liveliness token ``alive/<role>/<id>``."""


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


class Names(StrEnum):
    """What the id in a topic's key names: a robot, a leader, a role instance (the role's
    name beside it), or nothing (a topic without id: the clock)."""

    ROBOT = "robot"
    LEADER = "leader"
    MEMBER = "member"
    NOTHING = ""


class Reach(StrEnum):
    """Which of a topic's keys a role instance publishes or hears."""

    OWN = "own"
    """The key of its own id (agent i: ``robot/i/cmd``; its poses, ``pose/*/*/i``)."""
    EACH = "each"
    """The key of each of the run's robots (or leaders); the one key of a topic without id."""
    ANY = "any"
    """Every key of the topic, as one wildcard (``robot/*/cmd``)."""
    FOLLOWED = "followed"
    """The key of the leader its robot follows, if it follows one."""


EVERY_ROLE = "*"
"""A :class:`Route`'s publisher when every role publishes its own (its events)."""
RECORDER = "recorder"
"""The role that hears every topic and every token: the run's log."""


@dataclass(frozen=True)
class Route:
    """Who publishes a topic and who hears it."""

    kind: Kind
    message: type[Message]
    names: Names
    """What the id in its key names."""
    by: str
    """The role that publishes it (:data:`EVERY_ROLE`: each role its own)."""
    put: Reach
    """Which of its keys the publisher puts."""
    heard: tuple[tuple[str, Reach], ...] = ()
    """The roles that hear it, and which of its keys (besides the :data:`RECORDER`)."""
    realism: bool = False
    """Published only in runs whose simulated plant has ``[realism]`` terms."""


ROUTES: tuple[Route, ...] = (
    Route(Kind.STATE, RobotState, Names.ROBOT, "world", Reach.EACH, (("agent", Reach.OWN),)),
    Route(Kind.CMD, WheelCommand, Names.ROBOT, "agent", Reach.OWN, (("world", Reach.ANY),)),
    Route(Kind.TRUTH, TruePose, Names.ROBOT, "world", Reach.EACH, realism=True),
    Route(Kind.POSE, Pose, Names.ROBOT, "agent", Reach.OWN, (("agent", Reach.ANY),)),
    # The world hears the references too: a run nothing records is kept by its clock.
    Route(Kind.REF, LeaderRef, Names.LEADER, "leader", Reach.EACH,
          (("agent", Reach.FOLLOWED), ("world", Reach.EACH))),
    Route(Kind.CLOCK, WorldClock, Names.NOTHING, "world", Reach.EACH,
          (("leader", Reach.EACH),)),
    Route(Kind.STATUS, AgentStatus, Names.ROBOT, "agent", Reach.OWN),
    Route(Kind.EVENT, Event, Names.MEMBER, EVERY_ROLE, Reach.OWN),
)
"""Which role publishes each topic and which roles hear it (the docstring's table)."""

_ROUTES = {r.kind: r for r in ROUTES}
_MODELS: dict[Kind, type[Message]] = {r.kind: r.message for r in ROUTES}

ROLES = tuple(sorted({r.by for r in ROUTES} - {EVERY_ROLE}
                     | {role for r in ROUTES for role, _ in r.heard} | {RECORDER}))
"""Every role :data:`ROUTES` names, and the recorder."""


def route_of(kind: Kind) -> Route:
    """The :class:`Route` of a kind of topic (KeyError for liveliness tokens)."""
    return _ROUTES[kind]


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

    def of(self, kind: Kind, i: int | str) -> str:
        """The key of a topic of ``kind`` for id ``i`` (``"*"``: every id): robot i's poses
        in any cell, the one key of a topic without id; not for events and tokens, whose
        keys name a role too."""
        if kind is Kind.CLOCK:
            return self.clock
        build: dict[Kind, Callable[[int | str], str]] = {
            Kind.STATE: self.state, Kind.CMD: self.cmd, Kind.TRUTH: self.truth,
            Kind.POSE: self.poses_of, Kind.REF: self.ref, Kind.STATUS: self.status}
        return build[kind](i)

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


def _table() -> str:
    """:data:`ROUTES` as the table of the module's docstring."""

    def pattern(r: Route) -> str:
        if r.kind is Kind.POSE:
            return TOPICS.pose(("<cx>", "<cy>"), "<i>")
        if r.kind is Kind.EVENT:
            return TOPICS.event("<role>", "<id>")
        return TOPICS.of(r.kind, "<l>" if r.names is Names.LEADER else "<i>")

    def who(role: str, reach: Reach) -> str:
        name = "every role" if role == EVERY_ROLE else role
        return name if reach is Reach.EACH else f"{name} ({reach.value})"

    rows = [("topic", "message", "published by", "heard by")]
    rows += [(pattern(r), r.message.__name__,
              who(r.by, r.put) + (", [realism]" if r.realism else ""),
              ", ".join(who(*h) for h in r.heard) or "the log") for r in ROUTES]
    widths = [max(len(row[c]) for row in rows) for c in range(4)]
    rule = "  ".join("=" * w for w in widths)
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip()
             for row in rows]
    return "\n".join([rule, lines[0], rule, *lines[1:], rule, ""])


if __doc__ is not None:  # (None under python -OO)
    __doc__ += _table()
