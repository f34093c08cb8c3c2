"""Every message on the wire, as pydantic models; JSON encoded.

The only definition of each message: every role imports these, and the recorder writes
their JSON schemas into the MCAP file (``jsonschema`` encoding), so a log is
self-describing. Lengths in the config's unit, angles in rad, time in sim seconds.
"""

from __future__ import annotations

from enum import StrEnum

from pydantic import BaseModel, ConfigDict

__all__ = [
    "AgentStatus",
    "Event",
    "EventKind",
    "LeaderRef",
    "Message",
    "MessageError",
    "Pose",
    "RobotState",
    "WheelCommand",
    "WorldClock",
]


class MessageError(Exception):
    """A payload that is not the message its key promises."""


class Message(BaseModel):
    """A wire message: unknown fields are an error; :mod:`swarm.codec` encodes it."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class _PoseSample(Message):
    id: int
    tick: int
    t: float
    x: float
    y: float
    theta: float


class RobotState(_PoseSample):
    """world → agent i: its own pose at tick k (its motion-capture reading)."""


class Pose(_PoseSample):
    """agent i → peers, under its spatial cell: its pose at tick k."""


class WheelCommand(Message):
    """agent i → world: wheel speeds for tick k (inverse of eq. (2)), and their origin."""

    id: int
    tick: int
    t: float
    w_left: float
    w_right: float
    u: float
    omega: float
    theta_d: float
    neighbours: list[int]
    """N_i at tick k: the peers within R_s the command was computed from, in id order."""
    collision: bool = False


class LeaderRef(Message):
    """leader → the follower of virtual leader l: its pose and velocities at tick k."""

    id: int
    follower: int
    tick: int
    t: float
    x: float
    y: float
    theta: float
    u: float
    omega: float


class WorldClock(Message):
    """world → everyone: tick k has started (lockstep), or the world's time (realtime)."""

    tick: int
    t: float
    live: list[int]
    """Robots the world is integrating and waiting for."""
    final: bool = False
    """The last tick of the run: the world publishes nothing after it."""


class AgentStatus(Message):
    """agent i → observers: what it subscribes to and what it has heard, for inspection."""

    id: int
    zid: str
    """The agent's Zenoh session id, to match it with the router's view of subscribers."""
    tick: int
    t: float
    cells: list[tuple[int, int]]
    """The spatial cells whose pose keys it has declared subscribers on."""
    received: dict[int, int]
    """Pose messages received so far, per peer id."""
    neighbours: list[int]
    malformed: int
    missed_deadlines: int


class EventKind(StrEnum):
    PEER_JOIN = "peer_join"
    PEER_LEAVE = "peer_leave"
    MISSED_DEADLINE = "missed_deadline"
    MALFORMED = "malformed"
    STALE_COMMAND = "stale_command"
    ROBOT_LOST = "robot_lost"
    COLLISION = "collision"


class Event(Message):
    """Something an observer should see: topology switches, misses, bad input, failures."""

    role: str
    id: int
    tick: int
    t: float
    kind: EventKind
    peer: int | None = None
    detail: str = ""
