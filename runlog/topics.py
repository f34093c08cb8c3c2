"""What each channel of a log holds: wire topics by kind, and the recorder's own records.

Topic names. A wire message is written on the channel named by its topic, the key
*relative to the run's root* (``robot/1/state`` for ``swarm/<run_id>/robot/1/state``; the
shapes and their messages are :mod:`swarm.wire.keys`), so a log can be replayed under another run
id; the root is in the file's metadata. Channels the recorder derives start with ``/``
(``/tf``, ``/plot/distances``, ...): a Zenoh key never starts with ``/``, so a derived topic
can never collide with a wire key, whatever somebody publishes.

Every channel's encoding and schema come from :mod:`swarm.wire.codec` (the wire models' and the
recorder's models' JSON schemas) or :mod:`runlog.foxglove` (Foxglove's well-known ones).
"""

from __future__ import annotations

from collections.abc import Callable, Collection

from msgspec import Struct

from swarm.wire.keys import TICK_KINDS, Kind, parse

__all__ = [
    "DERIVED_PREFIX",
    "SAFETY_TOPIC",
    "TIMING_TOPIC",
    "CommandTiming",
    "Malformed",
    "Membership",
    "NeighbourSet",
    "SafetyIntervention",
    "is_derived",
    "is_wire",
    "of_kinds",
    "tick_topic",
    "trajectory_topic",
]

DERIVED_PREFIX = "/"
TIMING_TOPIC = "/timing/commands"
"""The realtime commands' timing (:class:`CommandTiming`), derived by the recorder."""
SAFETY_TOPIC = "/safety/interventions"
"""Every command the safety filter changed (:class:`SafetyIntervention`), derived by the
recorder (``[safety]``)."""


def is_derived(topic: str) -> bool:
    return topic.startswith(DERIVED_PREFIX)


def is_wire(topic: str) -> bool:
    """A wire message's channel (as opposed to a derived or diagnostics one)."""
    return not is_derived(topic)


def of_kinds(kinds: Collection[Kind]) -> Callable[[str], bool]:
    """A topic filter: the wire topics of these kinds."""

    def keep(topic: str) -> bool:
        key = parse(topic)
        return key is not None and key.kind in kinds

    return keep


trajectory_topic = of_kinds({Kind.STATE, Kind.CMD, Kind.TRUTH, Kind.REF})
"""What a Trajectory is rebuilt from: states, commands, true poses, leader references."""
tick_topic = of_kinds(TICK_KINDS)
"""What one lockstep tick exchanges (``swarm replay --verify`` reads these)."""
class _Record(Struct, frozen=True, forbid_unknown_fields=True):
    """A message the recorder itself writes (never on the wire)."""


class NeighbourSet(_Record, frozen=True):
    """Agent i's N_i at tick k, as its WheelCommand reported it."""

    id: int
    tick: int
    t: float
    neighbours: list[int]
    count: int


class CommandTiming(_Record, frozen=True):
    """A realtime command's timing, on the run's router's stamps (:mod:`swarm.analysis.timing`)."""

    id: int
    tick: int
    t: float
    latency_ms: float
    """From its state to it (ms): the router's stamps, else the recorder's arrivals; -1: the
    state was not heard."""
    late: bool
    """Later than one control period."""
    stale_peers: int
    """Neighbours whose pose was more than one control period older than its state."""


class SafetyIntervention(_Record, frozen=True):
    """A command the safety filter changed (:mod:`swarm.law.safety`): the controller's (u, ω)
    and what went to the wheels, as its WheelCommand reported them."""

    id: int
    tick: int
    t: float
    nominal_u: float
    nominal_omega: float
    u: float
    omega: float
    stopped: bool
    """No command kept every constraint: the robot was stopped."""


class Malformed(_Record, frozen=True):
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


class Membership(_Record, frozen=True):
    """A liveliness token appeared (alive) or went away: a role joined or left the run."""

    key: str
    role: str
    id: str
    alive: bool
    t: float
