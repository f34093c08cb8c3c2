"""What the ROS 2 plant knows of one real robot, as a small pure state machine: the pose it
took, whether the robot is held and why (:class:`Hold`, one enum), for how long it was driven
and who else drove it.

No IO, no clock: :class:`simworld.plants.ros2.Ros2Plant` reads the graph and the poses,
feeds each robot's :class:`RealRobot` what it saw (with the time), sends what
:meth:`RealRobot.command` says and publishes the :class:`Note` each transition returns as an
event. Kept this way so every transition is a unit test (``tests/simworld/test_real_robot.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from typing import NamedTuple

from swarm.config.ros2 import OnForeign
from swarm.law.control import wrap
from swarm.wire.messages import EventKind

__all__ = ["Hold", "Limits", "Note", "RealRobot"]


class Hold(Enum):
    """Why a robot is not sent its command, most binding first (:attr:`RealRobot.held`)."""

    TAKEN_OVER = "another node drives it"
    """A publisher not of this run is on its command topic: sent nothing until it goes."""
    JUMPED = "its pose jumped"
    """For the rest of the run: a motion-capture swap or glitch."""
    RESTARTED = "its node restarted"
    """For the rest of the run: its odometry began again where it stands."""
    GONE = "its graph is gone"
    """Its cmd subscription or pose publisher vanished: lost until both are back."""
    STALE = "its pose is lost"
    """No pose for longer than the loss limit: until one arrives."""
    NO_POSE = "no pose taken yet"


class Note(NamedTuple):
    """A transition's event: its kind and detail."""

    kind: EventKind
    detail: str


class Limits(NamedTuple):
    """What makes a pose implausible after the one before: the wheels' top speed and turn
    rate (config units, rad per s), the slack (s), and the length unit's name."""

    v_max: float
    w_max: float
    slack: float
    unit: str


@dataclass
class RealRobot:
    """One real robot's state; every method is a transition (its :class:`Note`, if any)."""

    id: int
    pose: tuple[float, float, float] | None = None
    """The newest plausible pose in the config's frame."""
    taken: float | None = None
    """When (monotonic s) that pose arrived."""
    lost_since: float | None = None
    """While its pose is lost: when the last one arrived."""
    gone: str | None = None
    """While its graph is gone: what is missing."""
    gone_at: float = 0.0
    """When (sim s) it went."""
    final: Hold | None = None
    """JUMPED or RESTARTED: held for the rest of the run."""
    drivers: dict[str, float] = field(default_factory=dict)
    """The foreign publishers on its command topic now, and since when (sim s)."""
    on_foreign: OnForeign | None = OnForeign.YIELD
    """What a foreign publisher does to it (``[ros2] on_foreign``; None: ``shared``, it is
    only reported)."""
    history: list[tuple[str, float, float | None]] = field(default_factory=list)
    """Every foreign publisher seen: (node, from, until; None while it still is)."""
    pose_sessions: set[str] = field(default_factory=set)
    """The sessions its pose has been published from."""
    driven: int = 0
    """Ticks it was sent its command."""

    @property
    def held(self) -> Hold | None:
        """Why it is not sent its command now (None: it is)."""
        if self.drivers and self.on_foreign is OnForeign.YIELD:
            return Hold.TAKEN_OVER
        if self.final is not None:
            return self.final
        if self.gone is not None:
            return Hold.GONE
        if self.lost_since is not None:
            return Hold.STALE
        if self.pose is None:
            return Hold.NO_POSE
        return None

    def take(self, pose: tuple[float, float, float], arrived: float, limits: Limits
             ) -> Note | None:
        """A new pose (config frame) that arrived at ``arrived``: kept unless it moved or
        turned farther than the wheels allow since the one before (then the robot is held
        for the rest of the run). Not taken after a jump or while its graph is gone; taken
        unchecked while another node drives it (its speed is not the swarm's)."""
        if self.final is Hold.JUMPED or self.gone is not None or arrived == self.taken:
            return None
        if self.pose is not None and self.taken is not None and not self.drivers:
            span = arrived - self.taken + limits.slack
            moved = math.hypot(pose[0] - self.pose[0], pose[1] - self.pose[1])
            turned = abs(wrap(pose[2] - self.pose[2]))
            if moved > limits.v_max * span or turned > limits.w_max * span:
                self.final = Hold.JUMPED
                return Note(EventKind.POSE_JUMP, (
                    f"moved {moved:g} {limits.unit} and turned {turned:.3f} rad in "
                    f"{arrived - self.taken:.3f} s (the wheels allow {limits.v_max * span:g} "
                    f"and {limits.w_max * span:.3f}); robot stopped for the rest of the run"))
        self.pose, self.taken = pose, arrived
        return None

    def age(self, age: float, limit: float, arrived: float, why: str) -> Note | None:
        """The newest pose, which arrived at ``arrived``, is ``age`` s old: lost past
        ``limit`` (``why``: what sets it), found again at the first one within it."""
        if age > limit and self.lost_since is None:
            self.lost_since = arrived
            return Note(EventKind.STALE_POSE, f"no pose for {age:.3f} s (more than "
                        f"{limit:.3f} s, {why}); robot sent zero velocity")
        if age <= limit and self.lost_since is not None:
            gap, self.lost_since = arrived - self.lost_since, None
            return Note(EventKind.POSE_RETURNED,
                        f"poses again after {gap:.3f} s without; robot driven again")
        return None

    def graph(self, missing: str | None, went: str | None, t: float, pose_topic: str,
              sessions: set[str], fresh_odometry: bool) -> list[Note]:
        """Its graph after a change: ``missing`` what of its subscription and publisher is
        gone now, ``went`` those that went since the last look (even if back already);
        ``sessions`` its pose publishers' sessions now (on ``pose_topic``). Gone: lost until
        both are there. Back from a new session with ``fresh_odometry`` (odometry from its
        start mark): held for the rest of the run."""
        notes = []
        if (missing is not None or went is not None) and self.gone is None:
            self.gone, self.gone_at = missing or went, t
            notes.append(Note(EventKind.ROS2_GRAPH, f"{self.gone} (its node died or "
                              "rebooted?): robot stopped, lost until they return"))
        if missing is not None or self.gone is None:
            return notes
        self.gone = None
        if fresh_odometry and not sessions <= self.pose_sessions:
            self.final = Hold.RESTARTED
            notes.append(Note(EventKind.ROS2_GRAPH, (
                f"back, but {pose_topic} comes from a new session: its odometry began again "
                "where the robot stands, no longer its start mark; robot stopped for the rest "
                "of the run")))
        else:
            notes.append(Note(EventKind.ROS2_GRAPH, "back: its subscriber and publisher are "
                              "there again; driven again"))
        self.pose_sessions |= sessions
        return notes

    def foreign(self, nodes: set[str], topic: str, t: float) -> list[Note]:
        """The publishers not of this run on its command topic ``topic`` now (their nodes):
        each that came and each that went is a note; while one is there and it
        yields (:attr:`on_foreign`), it is taken over (sent nothing), and driven again once
        none is."""
        notes = []
        for node in sorted(nodes - self.drivers.keys()):
            self.drivers[node] = t
            self.history.append((node, t, None))
            what = {OnForeign.YIELD: "the swarm sends it nothing until it goes",
                    OnForeign.STOP: "the run stops (on_foreign = \"stop\")",
                    None: "sharing intended ([ros2] shared): still driven"}[self.on_foreign]
            notes.append(Note(EventKind.FOREIGN_DRIVER, f"{node} publishes on {topic}: {what}"))
        for node in sorted(self.drivers.keys() - nodes):
            since = self.drivers.pop(node)
            k = next(k for k, (n, t0, end) in enumerate(self.history)
                     if n == node and t0 == since and end is None)
            self.history[k] = (node, since, t)
            yielded = self.on_foreign is OnForeign.YIELD and not self.drivers
            back = "; handed back to the swarm" if yielded else ""
            notes.append(Note(EventKind.FOREIGN_DRIVER,
                              f"{node} no longer publishes on {topic} (since t = {since:.2f} s)"
                              + back))
        return notes

    def command(self, v: float, omega: float) -> tuple[float, float] | None:
        """What to send it for the next dt: its command, zero velocity while held, nothing
        while another node drives it."""
        held = self.held
        if held is Hold.TAKEN_OVER:
            return None
        if held is not None:
            return 0.0, 0.0
        self.driven += 1
        return v, omega

    def account(self, dt: float, steps: int) -> str:
        """Its ``driven`` event at the run's end: for how long it was driven, why it was not
        at the end, and who else drove it when."""
        what = ("never driven" if self.driven == 0
                else f"driven {self.driven * dt:.2f} s of {steps * dt:g} s")
        if self.gone is not None:
            what += f"; gone since t = {self.gone_at:.2f} s ({self.gone})"
        elif self.final is Hold.RESTARTED:
            what += "; stopped after its node restarted"
        if self.history:
            what += "; also driven by " + ", ".join(
                f"{node} from t = {t0:.2f} s" + ("" if end is None else f" to {end:.2f} s")
                for node, t0, end in self.history)
        return what
