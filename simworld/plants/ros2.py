"""The ROS 2 plant: real robots (or any ROS 2 base) over rmw_zenoh, behind
:class:`simworld.plants.base.Plant` — its IO; each robot's state is a pure machine
(:class:`simworld.plants.real_robot.RealRobot`).

Each robot's pose (``nav_msgs/msg/Odometry`` or ``geometry_msgs/msg/PoseStamped``) becomes its
state through :class:`swarm.law.ros2_frame.FrameMap`; each wheel command becomes (u, ω)
(:func:`swarm.law.physics.applied`: saturation, then eq. (2)) and a ``Twist`` (or
``TwistStamped``). The plant's :class:`bus.ros2.node.Ros2Node` is a second Zenoh session on
the robots' router(s): nothing of the run is declared there, only poses and the graph come
back. The graph decides whether the run may start (:meth:`Ros2Plant.preflight`: every robot
ready, :mod:`bus.ros2.preflight`, and no other driver on its command topic unless ``[ros2]
shared``) and, during the run, which robots are held: zero velocity whenever the plant is
unsure (a lost or jumping pose, a vanished graph), nothing while another node drives one
(``[ros2] on_foreign``); :meth:`Ros2Plant.close` and the guard process
(:mod:`bus.ros2.guard`) send zeros at the end however the world ends.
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
from bus.ros2.preflight import Readiness, driver_line, drivers, problem_line, readiness
from bus.ros2.wire import ENTITY_KINDS
from swarm.config.model import Config
from swarm.config.ros2 import CmdType, OnForeign, PlantKind, PoseSource
from swarm.law.params import Body
from swarm.law.physics import applied_over
from swarm.law.ros2_frame import FrameMap
from swarm.wire.messages import NO_PEER, EventKind

from .pose_loss import LOSS_FRAMES, FrameIntervals, loss_after
from .real_robot import Hold, Limits, Note, RealRobot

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
    """What each row of wheel speeds makes (:func:`swarm.law.physics.applied`): forward
    speed (m/s) and yaw rate (rad/s)."""
    u, omega = applied_over(wheels[:, 0], wheels[:, 1], Body.of(cfg))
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
        """The pose subscription's callback for ``robot`` (a Zenoh thread: store only)."""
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
    lockstep); alone, or beside simulated ones in :class:`simworld.plants.mixed.MixedPlant`."""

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
        self.robots = {i: RealRobot(i, on_foreign=None if r.shared else r.on_foreign)
                       for i in self.ids}
        """Each robot's state (:class:`RealRobot`): why it is held, for how long driven."""
        self.sent = np.zeros((len(self.ids), 2))
        """(v m/s, ω rad/s) each robot was last sent: zero where the plant held it."""
        self.tick = 0
        self.halted: str | None = None
        """Why the plant stopped the run (``on_foreign = "stop"``), if it did."""
        m = cfg.robot
        self._limits = Limits(m.max_speed, 2 * m.max_speed / m.axle_length, r.jump_slack,
                              cfg.run.length_unit)
        self._poses = np.zeros((len(self.ids), 3))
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
        is not, or whose command topic another node publishes on (unless ``[ros2]
        shared``). Empty: all are ready and free, and their command types are settled."""
        self.graph.wait(lambda: all(x.ready for x in self.readiness().values()), timeout,
                        cancelled)
        ready = self.readiness()
        entities = self.graph.entities()
        r = self.cfg.ros2
        lines = [problem_line(r, x, entities) for x in ready.values() if not x.ready]
        if lines:
            return lines
        self.ready = ready
        if not r.shared:
            lines = [driver_line(r, i, nodes) for i in self.ids if (nodes := self._foreign(i))]
        for i in self.ids:
            self.robots[i].pose_sessions = {
                e.zid for e in self.graph.endpoints("MP", r.pose_topic_of(i))}
        return lines

    def _foreign(self, robot: int) -> set[str]:
        """The other drivers of ``robot`` (:func:`bus.ros2.preflight.drivers`): not on the
        plant's or its guard's sessions."""
        ours = set(self.node.zids) | set(self.guard.zids if self.guard is not None else ())
        return drivers(self.cfg.ros2, robot, self.graph.entities(), self.ready[robot].cmd_type,
                       ours)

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

    def _note(self, robot: int, note: Note | None) -> None:
        if note is not None:
            self._event(note.kind, robot, note.detail)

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
            robot, (ros, arrived) = self.robots[i], latest[i]
            self._note(i, robot.take(self.maps[i].to_config(*ros), arrived, self._limits))
            if robot.pose is not None:
                self._poses[row] = robot.pose
            why = f"{LOSS_FRAMES} frames of its stream" if limits[i] < cap else "cmd_timeout"
            self._note(i, robot.age(now - arrived, limits[i], arrived, why))
        return self._poses

    def step(self, wheels: F64) -> None:
        """Send each robot its velocity for the next dt (zero where the plant is unsure,
        nothing where another node drives it)."""
        v, omega = velocities(wheels, self.cfg)
        for row, i in enumerate(self.ids):
            sent = self.robots[i].command(float(v[row]), float(omega[row]))
            self.sent[row] = sent or (0.0, 0.0)
            if sent is not None:
                self._send(i, *sent)
        self.tick += 1
        if self.tick == self.cfg.steps:
            self._account()

    def _account(self) -> None:
        """Each robot's ``driven`` event: for how long it was driven, who else drove it."""
        dt, steps = self.cfg.run.dt, self.cfg.steps
        for i in self.ids:
            self._event(EventKind.DRIVEN, i, self.robots[i].account(dt, steps))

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
        """After any change of the graph, each robot's: its own subscription and publisher
        (gone, back, back from a new session) and the other drivers on its command topic
        (come, gone; with ``on_foreign = "stop"`` one coming stops the run)."""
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
            went_text = "; ".join(f"{e.topic}'s {ENTITY_KINDS[e.kind]} of {e.node_name} went"
                                  for e in went) or None
            sessions = {e.zid for e in self.graph.endpoints("MP", pose)}
            robot = self.robots[i]
            for note in robot.graph(self._missing(i), went_text, t, pose, sessions,
                                    r.pose_frame == "start"):
                self._note(i, note)
            for note in robot.foreign(self._foreign(i), cmd, t):
                self._note(i, note)
            if robot.drivers and not r.shared and r.on_foreign is OnForeign.STOP:
                self._halt(f"robot {i}: {cmd} is published on by "
                           f"{', '.join(sorted(robot.drivers))} (on_foreign = \"stop\")")

    def _halt(self, why: str) -> None:
        """Stop the run (the world's loop ends at its next tick; :meth:`close` sends the
        zeros), each robot's account said first."""
        if self.halted is None:
            self.halted = why
            self._account()
            self.role.stopping.set()

    def undriven(self) -> list[str]:
        """The robots the run did not drive to its end: never driven, or whose subscription
        or publisher was gone at the end (their last command, a zero, reached nobody)."""
        r, lines = self.cfg.ros2, []
        for i, robot in self.robots.items():
            if robot.driven == 0:
                lines.append(f"robot {i} was never driven: no command reached "
                             f"{r.cmd_topic_of(i)} while it had a subscriber")
            elif robot.gone is not None:
                lines.append(f"robot {i}: {robot.gone} since t = {robot.gone_at:.2f} s: "
                             f"driven {robot.driven * self.cfg.run.dt:.2f} s, then lost")
        return lines

    def close(self) -> None:
        """Zero velocity to every robot (but one another node drives), then the guard (which
        sends its zeros too) and the robots' session."""
        if self._closed:
            return
        self._closed = True
        for i in self.ids:
            if self.robots[i].held is not Hold.TAKEN_OVER:
                self._send(i, 0.0, 0.0)
        if self.guard is not None:
            self.guard.release()
        self.node.close()
