"""The ROS 2 plant: real robots (or any ROS 2 base) over rmw_zenoh, behind :class:`Plant`.

Each robot's pose (``nav_msgs/msg/Odometry`` or ``geometry_msgs/msg/PoseStamped``) becomes
its state through :class:`swarm.law.ros2_frame.FrameMap`; each wheel command, saturated at
``max_wheel_speed``, becomes (u, ω) by eq. (2) and a ``Twist`` (or ``TwistStamped``) of
forward speed u·metres_per_unit and yaw rate ω. The world's tick protocol paces it at the
wall clock and zeroes the wheels of a robot whose agent is lost or whose command is stale.

Two trust domains: the plant's :class:`bus.ros2.node.Ros2Node` is a second Zenoh session, on the
robots' router(s). Nothing of the run (keys, credentials, access rules) is declared there, and
the only things taken from it are the poses made states here and the robots' ROS 2 graph.

The graph (:mod:`bus.ros2.graph`, rmw_zenoh's liveliness tokens) decides what is sent, and
whether the run may start: :meth:`Ros2Plant.preflight` waits until every robot's cmd topic is
subscribed as a type the bridge sends (``cmd_type = "auto"``: the one the robot takes) and its
pose topic is published and heard (:mod:`bus.ros2.preflight`), else names, per robot, what is
there instead; only then :meth:`Ros2Plant.start` declares the command publishers and the
guard. During the run a robot whose cmd subscription or pose publisher vanishes is stopped
and treated as lost until both are back (``ros2_graph`` events); odometry whose publisher
came back from a new session (the node restarted, its odometry from zero again) is not
trusted again with ``frame = "start"``. At the last tick every robot's ``driven`` event says
for how long it was driven; :meth:`Ros2Plant.undriven` names those never driven or gone at
the end, and the world then exits non-zero.

It never leaves a robot driving when it cannot be sure of the command:

- a robot whose pose is lost (older than ``realtime.cmd_timeout``; with motion capture,
  :data:`simworld.pose_loss.LOSS_FRAMES` frames of its stream) is sent zero velocity until a
  pose arrives again (``stale_pose``, then ``pose_returned``);
- a pose that moved farther, or turned more, than the wheel limit allows in the time since
  the last one (plus ``ros2.jump_slack``) stops that robot for the rest of the run
  (``pose_jump``): a motion-capture swap or glitch;
- :meth:`close` (the run's end, SIGINT/SIGTERM, the launcher's death: the world's death
  signal is SIGTERM for this plant) sends every robot zero velocity;
- if the world process itself is SIGKILLed, :mod:`bus.ros2.guard` (a small process of its
  own, started here) sees its pipe close and sends the zeros.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bus.closing import Closing
from bus.role import Role
from bus.ros2.graph import Graph
from bus.ros2.guard import Guard, GuardTask
from bus.ros2.messages import PlanarPose, planar_pose, twist
from bus.ros2.node import Ros2Node, Ros2Publisher
from bus.ros2.preflight import Readiness, problem_line, readiness
from bus.ros2.wire import ENTITY_KINDS
from swarm.config.model import Config
from swarm.config.ros2 import CmdType, PlantKind, PoseSource
from swarm.law.control import wrap
from swarm.law.kinematics import saturate_wheels
from swarm.law.ros2_frame import FrameMap
from swarm.law.wheels import wheels_to_unicycle
from swarm.wire.messages import NO_PEER, EventKind

from .pose_loss import LOSS_FRAMES, FrameIntervals, loss_after

__all__ = ["Ros2Plant", "frame_maps", "velocities"]

F64 = NDArray[np.float64]

GUARD_START_TIMEOUT = 30.0
"""Wall seconds for the guard process to start and declare its publishers (a Python process
importing Zenoh and rosbags: a second or two, more on a loaded machine)."""


def frame_maps(cfg: Config) -> dict[int, FrameMap]:
    """Each ROS 2 robot's map between the config's frame and its pose's frame."""
    r, real = cfg.ros2, set(cfg.robot_ids_on(PlantKind.ROS2))
    if r.pose_frame == "start":
        return {rc.id: FrameMap.at_start(rc.start, r.metres_per_unit) for rc in cfg.robots
                if rc.id in real}
    shared = FrameMap(*r.origin, r.metres_per_unit)
    return dict.fromkeys(sorted(real), shared)


def velocities(wheels: F64, cfg: Config) -> tuple[F64, F64]:
    """Eq. (2) of the saturated wheel speeds: forward speed (m/s) and yaw rate (rad/s)."""
    m = cfg.robot
    wl, wr = saturate_wheels(wheels[:, 0], wheels[:, 1], m.max_wheel_speed)
    u, omega = wheels_to_unicycle(wl, wr, m.wheel_radius, m.axle_length)
    return u * cfg.ros2.metres_per_unit, omega


class _Latest:
    """The newest pose of each robot and when it arrived (monotonic s); the callbacks
    store here, under one lock."""

    def __init__(self, clock: Callable[[], float]) -> None:
        self.clock = clock
        self.lock = threading.Lock()
        self.pose: dict[int, tuple[PlanarPose, float]] = {}
        self.arrived = threading.Condition(self.lock)
        self.frames = FrameIntervals()

    def on_pose(self, robot: int) -> Callable[[Any], None]:
        def store(msg: Any) -> None:
            p = planar_pose(msg)
            if not all(map(math.isfinite, p)):
                return  # never a state
            with self.lock:
                self.pose[robot] = (p, now := self.clock())
                self.frames.arrived(robot, now)
                self.arrived.notify_all()

        return store


class Ros2Plant(Closing):
    """The config's ROS 2 robots as the world's plant (realtime only: the config refuses
    lockstep); alone, or beside simulated ones in :class:`simworld.mixed_plant.MixedPlant`."""

    @classmethod
    def open(cls, role: Role) -> Ros2Plant:
        """The session on the robots' router(s), watching their graph and poses; raises
        :class:`bus.session.SessionError` naming what could not be reached."""
        r = role.cfg.ros2
        return cls(role, Ros2Node.open(r.connect, r.domain_id, r.node, settings=r.zenoh))

    def __init__(self, role: Role, node: Ros2Node,
                 clock: Callable[[], float] = time.monotonic) -> None:
        """``clock``: when a pose arrived and how old it is (seconds; the wall clock's)."""
        self.role, self.cfg, self.node = role, role.cfg, node
        self.guard: Guard | None = None
        self.clock = clock
        cfg, r = role.cfg, role.cfg.ros2
        self.ids = cfg.robot_ids_on(PlantKind.ROS2)
        """The robots it drives, in id order: its rows of :meth:`poses` and :meth:`step`."""
        self.maps = frame_maps(cfg)
        self.latest = _Latest(clock)
        self.graph = Graph(clock)
        node.watch_graph(self.graph.on_token)
        for i in self.ids:
            node.subscribe(r.pose_topic_of(i), r.pose.ros_type, self.latest.on_pose(i))
        self._pubs: dict[int, Ros2Publisher] = {}
        self.ready: dict[int, Readiness] = {}
        """Each robot's readiness at the start: the type its commands go out as."""
        self.routers: dict[int, int] = {}
        """The router (index into ``[ros2] connect``) each robot's commands go out on."""
        self.gone: dict[int, str] = {}
        """Robots whose cmd subscription or pose publisher is gone now, and what is missing."""
        self.restarted: set[int] = set()
        """Robots whose odometry came back from a new node: stopped for the rest of the run."""
        self._pose_zids: dict[int, set[str]] = {}
        """The sessions each robot's pose has been published from."""
        self.driven: dict[int, int] = dict.fromkeys(self.ids, 0)
        """Ticks each robot was sent its command with its subscription there."""
        self.gone_at: dict[int, float] = {}
        """When (sim s) each robot now gone went."""
        self._poses = np.zeros((len(self.ids), 3))
        self.sent = np.zeros((len(self.ids), 2))
        """(v m/s, ω rad/s) each robot was last sent: zero where the plant held it."""
        self._taken: dict[int, float] = {}
        """When the pose in the states arrived, per robot (monotonic s)."""
        self.stale: set[int] = set()
        self._lost_since: dict[int, float] = {}
        """When the last pose before a loss arrived, per robot lost now (monotonic s)."""
        self.jumped: set[int] = set()
        self.tick = 0
        m = cfg.robot
        self._v_max = m.max_speed
        self._w_max = 2 * m.max_speed / m.axle_length
        self._closed = False
        self._announced = False
        self._malformed = 0
        """Malformed pose payloads reported so far (``Ros2Node.malformed``)."""

    def describe(self, robot: int) -> str:
        """Where robot ``robot`` is read and driven (the ``plant`` event's detail)."""
        r = self.cfg.ros2
        ready = self.ready[robot]
        chosen = (f", chosen by cmd_type auto: subscribed so by {', '.join(ready.cmd_by)}"
                  if r.cmd_type is CmdType.AUTO else "")
        return (f"ros2 router {r.connect[self.routers[robot]]} domain {r.domain_id}: pose "
                f"{r.pose_topic_of(robot)} ({r.pose.ros_type}), cmd {r.cmd_topic_of(robot)} "
                f"({ready.cmd_type}{chosen}), {r.pose_frame} frame, "
                f"{r.metres_per_unit:g} m/unit")

    def readiness(self) -> dict[int, Readiness]:
        """Every robot's readiness in the graph now."""
        entities = self.graph.entities()
        with self.latest.lock:
            posed = set(self.latest.pose)
        return {i: readiness(self.cfg.ros2, i, entities, i in posed) for i in self.ids}

    def preflight(self, timeout: float, cancelled: Callable[[], bool]) -> list[str]:
        """Wait up to ``timeout`` wall s for every robot to be ready; one line for each that
        is not (empty: all are, and their command types are settled)."""
        self.graph.wait(lambda: all(x.ready for x in self.readiness().values()), timeout,
                        cancelled)
        ready = self.readiness()
        entities = self.graph.entities()
        lines = [problem_line(self.cfg.ros2, x, entities) for x in ready.values() if not x.ready]
        if not lines:
            self.ready = ready
            r = self.cfg.ros2
            self._pose_zids = {i: {e.zid for e in self.graph.endpoints("MP", r.pose_topic_of(i))}
                               for i in self.ids}
        return lines

    def start(self, guard: bool = True) -> None:
        """The command publishers, of each robot's type, and (``guard``) the guard (after
        :meth:`preflight`); raises :class:`bus.session.SessionError` if the guard fails."""
        r = self.cfg.ros2
        self.routers = {i: self._router_of(i) for i in self.ids}
        commands = [(r.cmd_topic_of(i), str(self.ready[i].cmd_type), self.routers[i])
                    for i in self.ids]
        for i, (topic, ros_type, via) in zip(self.ids, commands, strict=True):
            self._pubs[i] = self.node.publisher(topic, ros_type, via=via)
        self.graph.take_changes()  # the start is the graph as preflight saw it
        if guard:
            task = GuardTask(list(r.connect), r.domain_id, r.node, commands, r.cmd_frame_id,
                             dict(r.zenoh))
            self.guard = Guard.start(task, timeout=GUARD_START_TIMEOUT)

    def _event(self, kind: EventKind, robot: int, detail: str) -> None:
        self.role.event(kind, self.tick, self.tick * self.cfg.run.dt, peer=robot, detail=detail)

    def poses(self) -> F64:
        """The newest plausible pose of every robot, in the config's frame."""
        if not self._announced:
            self._announced = True
            for i in self.ids:
                self._event(EventKind.PLANT, i, self.describe(i))
        self._watch_graph()
        if self.node.malformed > self._malformed:
            self._event(EventKind.MALFORMED, NO_PEER, f"{self.node.malformed - self._malformed} "
                        "payloads on the robots' pose topics were not their CDR; dropped")
            self._malformed = self.node.malformed
        now = self.clock()
        mocap, cap = self.cfg.ros2.pose is PoseSource.POSE, self.cfg.realtime.cmd_timeout
        with self.latest.lock:
            latest = dict(self.latest.pose)
            limits = {i: loss_after(self.latest.frames.typical(i), mocap, cap) for i in latest}
        for row, i in enumerate(self.ids):
            if i not in latest:
                continue
            ros, arrived = latest[i]
            if arrived != self._taken.get(i) and i not in self.jumped and i not in self.gone:
                self._take(row, i, self.maps[i].to_config(*ros), arrived)
            self._watch_loss(i, now - arrived, limits[i], arrived)
        return self._poses

    def _watch_loss(self, i: int, age: float, limit: float, arrived: float) -> None:
        """A pose older than ``limit`` (:func:`simworld.pose_loss.loss_after`) is lost: the
        robot is sent zero velocity until one arrives again."""
        if age > limit and i not in self.stale:
            self.stale.add(i)
            self._lost_since[i] = arrived
            why = (f"{LOSS_FRAMES} frames of its stream" if limit < self.cfg.realtime.cmd_timeout
                   else "cmd_timeout")
            self._event(EventKind.STALE_POSE, i, f"no pose for {age:.3f} s (more than "
                        f"{limit:.3f} s, {why}); robot sent zero velocity")
        elif age <= limit and i in self.stale:
            self.stale.discard(i)
            gap = arrived - self._lost_since.pop(i)
            self._event(EventKind.POSE_RETURNED, i,
                        f"poses again after {gap:.3f} s without; robot driven again")

    def _take(self, row: int, i: int, pose: tuple[float, float, float], arrived: float) -> None:
        """Accept a new pose unless it is implausible after the one before."""
        before = self._taken.get(i)
        if before is not None:
            span = arrived - before + self.cfg.ros2.jump_slack
            px, py, pth = self._poses[row].tolist()
            moved = math.hypot(pose[0] - px, pose[1] - py)
            turned = abs(wrap(pose[2] - pth))
            if moved > self._v_max * span or turned > self._w_max * span:
                self.jumped.add(i)
                self._event(EventKind.POSE_JUMP, i, (
                    f"moved {moved:g} {self.cfg.run.length_unit} and turned {turned:.3f} rad "
                    f"in {arrived - before:.3f} s (the wheels allow {self._v_max * span:g} "
                    f"and {self._w_max * span:.3f}); robot stopped for the rest of the run"))
                return
        self._poses[row] = pose
        self._taken[i] = arrived

    def step(self, wheels: F64) -> None:
        """Send each robot its velocity for the next dt (zero where the plant is unsure)."""
        v, omega = velocities(wheels, self.cfg)
        for row, i in enumerate(self.ids):
            if (i in self.stale or i in self.jumped or i not in self._taken or i in self.gone
                    or i in self.restarted):
                self.sent[row] = 0.0, 0.0
            else:
                self.sent[row] = v[row], omega[row]
                self.driven[i] += 1
            self._send(i, *self.sent[row].tolist())
        self.tick += 1
        if self.tick == self.cfg.steps:
            self._report_driven()

    def _router_of(self, robot: int) -> int:
        """The router robot ``robot``'s cmd subscription is seen on (the first, if several)."""
        r, cmd_type = self.cfg.ros2, self.ready[robot].cmd_type
        return min((k for e in self.graph.endpoints("MS", r.cmd_topic_of(robot))
                    if e.ros_type == cmd_type for k in self.graph.routers_of(e)), default=0)

    def _send(self, robot: int, v: float, omega: float) -> None:
        pub = self._pubs.get(robot)
        if pub is not None:  # none before start(): nothing is sent before the preflight
            pub.put(twist(v, omega, pub.ros_type, frame_id=self.cfg.ros2.cmd_frame_id,
                          stamp_ns=time.time_ns()))

    def _missing(self, robot: int) -> str | None:
        """What of the robot's graph is gone now: its cmd subscription of the type it is
        sent, its pose publisher (None: both are there)."""
        r = self.cfg.ros2
        cmd, pose = r.cmd_topic_of(robot), r.pose_topic_of(robot)
        cmd_type = self.ready[robot].cmd_type
        missing = []
        if not any(e.ros_type == cmd_type for e in self.graph.endpoints("MS", cmd)):
            missing.append(f"{cmd} has no subscriber of {cmd_type}")
        if not any(e.ros_type == r.pose.ros_type for e in self.graph.endpoints("MP", pose)):
            missing.append(f"{pose} has no publisher")
        return "; ".join(missing) or None

    def _watch_graph(self) -> None:
        """After any change of the graph: a robot whose subscription or publisher went (even
        if already back) is stopped and lost until both are there; odometry back from a new
        session (``frame = "start"``) stops it for the rest of the run."""
        changes = self.graph.take_changes() if self.ready else []
        if not changes:
            return
        r = self.cfg.ros2
        t = self.tick * self.cfg.run.dt
        for i in self.ids:
            # The robot's own: the subscription its commands go to and its pose's publisher
            # (a teleop node's publisher on cmd_vel, RViz's subscriber to odom are not it).
            cmd, pose, cmd_type = r.cmd_topic_of(i), r.pose_topic_of(i), self.ready[i].cmd_type
            went = [e for c in changes if not c.alive and (
                ((e := c.entity).kind == "MS" and e.topic == cmd and e.ros_type == cmd_type)
                or (e.kind == "MP" and e.topic == pose))]
            missing = self._missing(i)
            if (missing is not None or went) and i not in self.gone:
                what = missing or "; ".join(f"{e.topic}'s {ENTITY_KINDS[e.kind]} of "
                                            f"{e.node_name} went" for e in went)
                self.gone[i], self.gone_at[i] = what, t
                self._event(EventKind.ROS2_GRAPH, i, f"{what} (its node died or rebooted?): "
                            "robot stopped, lost until they return")
            if missing is not None or i not in self.gone:
                continue
            del self.gone[i], self.gone_at[i]
            zids = {e.zid for e in self.graph.endpoints("MP", r.pose_topic_of(i))}
            if r.pose_frame == "start" and not zids <= self._pose_zids[i]:
                self.restarted.add(i)
                self._event(EventKind.ROS2_GRAPH, i, (
                    f"back, but {r.pose_topic_of(i)} comes from a new session: its odometry "
                    "began again where the robot stands, no longer its start mark; robot "
                    "stopped for the rest of the run"))
            else:
                self._event(EventKind.ROS2_GRAPH, i, "back: its subscriber and publisher are "
                            "there again; driven again")
            self._pose_zids[i] |= zids

    def _report_driven(self) -> None:
        """Each robot's ``driven`` event: for how long it was driven of the run."""
        dt, total = self.cfg.run.dt, self.cfg.steps * self.cfg.run.dt
        for i in self.ids:
            if self.driven[i] == 0:
                what = "never driven"
            else:
                what = f"driven {self.driven[i] * dt:.2f} s of {total:g} s"
            if i in self.gone:
                what += f"; gone since t = {self.gone_at[i]:.2f} s ({self.gone[i]})"
            elif i in self.restarted:
                what += "; stopped after its node restarted"
            self._event(EventKind.DRIVEN, i, what)

    def undriven(self) -> list[str]:
        """The robots the run did not drive to its end: never driven, or whose subscription
        or publisher was gone at the end (their last command, a zero, reached nobody)."""
        r = self.cfg.ros2
        lines = []
        for i in self.ids:
            if self.driven[i] == 0:
                lines.append(f"robot {i} was never driven: no command reached "
                             f"{r.cmd_topic_of(i)} while it had a subscriber")
            elif i in self.gone:
                lines.append(f"robot {i}: {self.gone[i]} since t = {self.gone_at[i]:.2f} s: "
                             f"driven {self.driven[i] * self.cfg.run.dt:.2f} s, then lost")
        return lines

    def close(self) -> None:
        """Zero velocity to every robot, then the guard (which sends its zeros too) and the
        robots' session."""
        if self._closed:
            return
        self._closed = True
        for i in self.ids:
            self._send(i, 0.0, 0.0)
        if self.guard is not None:
            self.guard.release()
        self.node.close()
