"""Every message on the wire, as msgspec structs; JSON encoded.

The only definition of each message: every role imports these, and the recorder writes
their JSON schemas into the MCAP file (``jsonschema`` encoding), so a log is
self-describing. Lengths in the config's unit, angles in rad, time in sim seconds; a pose's
θ is eq. (1)'s: θ = 0 points along +y, the heading is R(θ) = [−sin θ, cos θ], counter-
clockwise positive (a leader's likewise).

Nothing on the bus is trusted because it arrived: decoding (:func:`swarm.wire.codec.decode`)
refuses unknown fields, NaN and ±inf (JSON's ``NaN``/``Infinity`` literals, and ``null`` where
a number belongs, which is what a sender's NaN encodes to), any float beyond ±:data:`LIMIT`,
and negative ticks and times, so no such value reaches the control law or the world's
integrator. (Whether an id belongs to the run, or a tick to the run's length, depends on the
config: ``bus.role`` checks that.)

msgspec, not pydantic, because these are the tick path's messages: a struct is built in a
tenth of a model's time and encoded and decoded with its constraints in a fifth, and the
module imports in 2 MB instead of pydantic's 12 (the config, read once, stays pydantic).
Constructing a struct does not validate it; what is checked is what arrives.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Annotated

from msgspec import Meta, Struct

__all__ = [
    "LIMIT",
    "NO_PEER",
    "AgentStatus",
    "Event",
    "EventKind",
    "Extra",
    "LeaderRef",
    "Message",
    "MessageError",
    "PeerCount",
    "Pose",
    "RobotState",
    "StatusCell",
    "TruePose",
    "WheelCommand",
    "WorldClock",
]


class MessageError(Exception):
    """A payload that is not the message its key promises."""


LIMIT = 1e12
"""No physical quantity of a run comes near this, in any unit the configs use (1e12 cm is
ten million km; 1e12 rad/s is no wheel): a value beyond it is an error, not a measurement."""

Real = Annotated[float, Meta(ge=-LIMIT, le=LIMIT)]
Tick = Annotated[int, Meta(ge=0)]
Time = Annotated[float, Meta(ge=0.0, le=LIMIT)]


NO_PEER = -1
"""``Event.peer`` of an event about no peer in particular (and ``WheelCommand.ref_tick``
of a command that used no reference)."""


class Message(Struct, frozen=True, forbid_unknown_fields=True):
    """A wire message: unknown fields, non-finite and out-of-range numbers are errors when
    it is decoded; :mod:`swarm.wire.codec` encodes and decodes it."""


class _PoseSample(Message, frozen=True):
    id: int
    tick: Tick
    t: Time
    x: Real
    y: Real
    theta: Real


class RobotState(_PoseSample, frozen=True):
    """world → agent i: its own pose at tick k (its motion-capture reading)."""


class TruePose(_PoseSample, frozen=True):
    """world → the log, with ``[realism]``: robot i's true pose at tick k (its RobotState is
    then the reading it was told), the (u, ω) its wheels applied from tick k-1 to k (0 at
    tick 0), and the tick whose true pose tick k's reading shows (:mod:`swarm.law.sensing`)."""

    u: Real
    omega: Real
    source: Tick


class Pose(_PoseSample, frozen=True):
    """agent i → peers, under its spatial cell: its pose at tick k."""


class Extra(Message, frozen=True):
    """A named figure a user's controller returned with its command (``(u, ω, extras)``)."""

    name: str
    value: Real


class WheelCommand(Message, frozen=True):
    """agent i → world: wheel speeds for tick k (inverse of eq. (2)), and their origin."""

    id: int
    tick: Tick
    t: Time
    w_left: Real
    w_right: Real
    u: Real
    omega: Real
    theta_d: Real
    neighbours: list[int]
    """N_i at tick k: the peers within R_s the command was computed from, in id order."""
    collision: bool = False
    neighbour_ticks: list[Tick] = []
    """The tick of each neighbour's pose it used, as ``neighbours``: in lockstep all k; in
    realtime the latest pose the agent had (so ``swarm replay --verify`` can recompute it)."""
    ref_tick: Annotated[int, Meta(ge=NO_PEER)] = NO_PEER
    """The tick of the leader reference it used; -1: none (not a follower, or none yet)."""
    nominal_u: Real = 0.0
    """With ``[safety]``: the controller's u before the safety filter (``u`` is what the
    filter let through); 0 without."""
    nominal_omega: Real = 0.0
    """With ``[safety]``: the controller's ω before the safety filter; 0 without."""
    intervened: bool = False
    """The safety filter changed the controller's command (``stopped`` included)."""
    stopped: bool = False
    """No command kept every safety constraint: the filter stopped the robot (u = ω = 0)."""
    extras: list[Extra] = []
    """A user controller's extras (``[controller]``), by name; none for the paper's law."""


class LeaderRef(Message, frozen=True):
    """leader → the follower of virtual leader l: its pose and velocities at tick k."""

    id: int
    follower: int
    tick: Tick
    t: Time
    x: Real
    y: Real
    theta: Real
    u: Real
    omega: Real


class WorldClock(Message, frozen=True):
    """world → everyone: tick k has started (lockstep), or the world's time (realtime)."""

    tick: Tick
    t: Time
    live: list[int]
    """Robots the world is integrating and waiting for."""
    final: bool = False
    """The last tick of the run: the world publishes nothing after it."""


class StatusCell(Message, frozen=True):
    """A spatial cell (cx, cy) = floor((x, y) / s) of the pose key space."""

    cx: int
    cy: int


class PeerCount(Message, frozen=True):
    """How many pose messages an agent has received from one peer."""

    id: int
    count: int


class AgentStatus(Message, frozen=True):
    """agent i → observers: what it subscribes to and what it has heard, for inspection.

    Lists of objects, not tuples or maps, so the log's JSON schema stays within what
    Foxglove's schema reader accepts (every field typed; see :func:`swarm.wire.codec.model_schema`).
    """

    id: int
    zid: str
    """The agent's Zenoh session id, to match it with the router's view of subscribers."""
    tick: Tick
    t: Time
    cells: list[StatusCell]
    """The spatial cells whose pose keys it has declared subscribers on, in (cx, cy) order."""
    received: list[PeerCount]
    """Pose messages received so far, per peer id, in id order."""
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
    ROBOT_REJOINED = "robot_rejoined"
    """Its agent's token came back (a restart, a healed partition): served again."""
    UNRESPONSIVE = "unresponsive"
    """lockstep: ``max_missed`` deadlines in a row; the world no longer waits for it."""
    RESPONSIVE = "responsive"
    """An unresponsive robot's command arrived again: the world waits for it again."""
    COLLISION = "collision"
    FAULT = "fault"
    """A fault declared in the config ([[faults]]) starts or ends."""
    PLANT = "plant"
    """What the world drives a robot through (a ROS 2 plant: its router and topics)."""
    STALE_POSE = "stale_pose"
    """A ROS 2 robot's pose is lost (older than ``realtime.cmd_timeout``, or a few frames of a
    motion-capture stream: :mod:`simworld.plants.pose_loss`): it is sent zero velocity."""
    POSE_RETURNED = "pose_returned"
    """A ROS 2 robot whose pose was lost (``stale_pose``) has one again: driven again."""
    POSE_JUMP = "pose_jump"
    """A ROS 2 robot's pose moved beyond what its wheels allow: stopped for the rest of the run."""
    ROS2_GRAPH = "ros2_graph"
    """A ROS 2 robot's cmd subscription or pose publisher vanished from its graph (its node
    died, it rebooted) or came back: stopped and lost while gone."""
    DRIVEN = "driven"
    """At the end of a ROS 2 run, per robot: how long the world drove it (or that it never
    was), and who else did when."""
    FOREIGN_DRIVER = "foreign_driver"
    """A publisher not of this run appeared on a ROS 2 robot's command topic, or went (the
    detail names its node): the robot is handed over to it meanwhile, or the run stops
    (``[ros2] on_foreign``)."""
    SAFETY_STOP = "safety_stop"
    """No command kept every ``[safety]`` constraint: the agent stopped its robot (said once
    when the stop begins; each stopped command says ``stopped``)."""
    CONTROLLER_FAULT = "controller_fault"
    """A user's controller (``[controller]``) raised, returned no (u, ω) of finite numbers or
    overran its budget: this robot's command is a stop (at the first tick of each run of
    such ticks; ``detail`` names the controller and what it did)."""
    OBSTACLE_CONTACT = "obstacle_contact"
    """A robot's (true) centre entered one of the config's obstacles (``[[obstacles]]``)."""


class Event(Message, frozen=True):
    """Something an observer should see: topology switches, misses, bad input, failures."""

    role: str
    id: int
    tick: Tick
    t: Time
    kind: EventKind
    peer: Annotated[int, Meta(description=f"the robot the event is about; {NO_PEER}: none")] = (
        NO_PEER)
    """The robot the event is about, or :data:`NO_PEER` (-1): one typed integer field, so
    the log's schema has no ``anyOf``."""
    detail: str = ""
