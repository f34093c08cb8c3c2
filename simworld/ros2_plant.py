"""The ROS 2 plant: real robots (or any ROS 2 base) over rmw_zenoh, behind :class:`Plant`.

Each robot's pose (``nav_msgs/msg/Odometry`` or ``geometry_msgs/msg/PoseStamped``) becomes
its state through :class:`swarm.law.ros2_frame.FrameMap`; each wheel command, saturated at
``max_wheel_speed``, becomes (u, ω) by eq. (2) and a ``Twist`` (or ``TwistStamped``) of
forward speed u·metres_per_unit and yaw rate ω. The world's tick protocol paces it at the
wall clock and zeroes the wheels of a robot whose agent is lost or whose command is stale.

Two trust domains: the plant's :class:`bus.ros2.Ros2Node` is a second Zenoh session, on the
robots' router. Nothing of the run (keys, credentials, access rules) is declared there, and
the only things taken from it are the poses made states here.

It never leaves a robot driving when it cannot be sure of the command:

- a robot whose pose is lost (older than ``realtime.cmd_timeout``; with motion capture,
  :data:`simworld.pose_loss.LOSS_FRAMES` frames of its stream) is sent zero velocity until a
  pose arrives again (``stale_pose``, then ``pose_returned``);
- a pose that moved farther, or turned more, than the wheel limit allows in the time since
  the last one (plus ``ros2.jump_slack``) stops that robot for the rest of the run
  (``pose_jump``): a motion-capture swap or glitch;
- :meth:`close` (the run's end, SIGINT/SIGTERM, the launcher's death: the world's death
  signal is SIGTERM for this plant) sends every robot zero velocity;
- if the world process itself is SIGKILLed, :mod:`bus.ros2_guard` (a small process of its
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
from bus.ros2 import PlanarPose, Ros2Node, Ros2Publisher, planar_pose, topic_key, twist
from bus.ros2_guard import Guard, GuardTask
from bus.session import SessionError
from swarm.config.model import Config
from swarm.config.ros2 import PlantKind, PoseSource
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
        """The session on the robots' router and the guard; raises
        :class:`bus.session.SessionError` naming what could not be reached."""
        r = role.cfg.ros2
        node = Ros2Node.open(r.connect, r.domain_id, r.node, settings=r.zenoh)
        task = GuardTask(list(r.connect), r.domain_id, r.node,
                         [(r.cmd_topic_of(i), r.cmd_type.value)
                          for i in role.cfg.robot_ids_on(PlantKind.ROS2)],
                         r.cmd_frame_id, dict(r.zenoh))
        try:
            guard = Guard.start(task, timeout=GUARD_START_TIMEOUT)
        except SessionError:
            node.close()
            raise
        return cls(role, node, guard)

    def __init__(self, role: Role, node: Ros2Node, guard: Guard | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        """``clock``: when a pose arrived and how old it is (seconds; the wall clock's)."""
        self.role, self.cfg, self.node, self.guard = role, role.cfg, node, guard
        self.clock = clock
        cfg, r = role.cfg, role.cfg.ros2
        self.ids = cfg.robot_ids_on(PlantKind.ROS2)
        """The robots it drives, in id order: its rows of :meth:`poses` and :meth:`step`."""
        self.maps = frame_maps(cfg)
        self.latest = _Latest(clock)
        self._pubs: dict[int, Ros2Publisher] = {}
        for i in self.ids:
            node.subscribe(r.pose_topic_of(i), r.pose.ros_type, self.latest.on_pose(i))
            self._pubs[i] = node.publisher(r.cmd_topic_of(i), r.cmd_type.value)
        self._poses = np.zeros((len(self.ids), 3))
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
        return (f"ros2 router {','.join(r.connect)} domain {r.domain_id}: pose "
                f"{r.pose_topic_of(robot)} ({r.pose.ros_type}), cmd {r.cmd_topic_of(robot)} "
                f"({r.cmd_type.value}), {r.pose_frame} frame, {r.metres_per_unit:g} m/unit")

    def missing_poses(self, timeout: float, cancelled: Callable[[], bool]) -> list[int]:
        """Wait up to ``timeout`` wall s for every robot's first pose; those still missing."""
        until = self.clock() + timeout
        with self.latest.lock:
            while True:
                missing = [i for i in self.ids if i not in self.latest.pose]
                left = until - self.clock()
                if not missing or left <= 0 or cancelled():
                    return missing
                self.latest.arrived.wait(min(left, 0.2))

    def missing_line(self, robot: int) -> str:
        r = self.cfg.ros2
        topic = r.pose_topic_of(robot)
        return (f"robot {robot}: no pose on {topic} ({r.pose.ros_type}, Zenoh key "
                f"{topic_key(r.domain_id, topic, r.pose.ros_type)}) from "
                f"{','.join(r.connect)} within {r.pose_timeout:g} s")

    def _event(self, kind: EventKind, robot: int, detail: str) -> None:
        self.role.event(kind, self.tick, self.tick * self.cfg.run.dt, peer=robot, detail=detail)

    def poses(self) -> F64:
        """The newest plausible pose of every robot, in the config's frame."""
        if not self._announced:
            self._announced = True
            for i in self.ids:
                self._event(EventKind.PLANT, i, self.describe(i))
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
            if arrived != self._taken.get(i) and i not in self.jumped:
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
            if i in self.stale or i in self.jumped or i not in self._taken:
                self._send(i, 0.0, 0.0)
            else:
                self._send(i, float(v[row]), float(omega[row]))
        self.tick += 1

    def _send(self, robot: int, v: float, omega: float) -> None:
        r = self.cfg.ros2
        self._pubs[robot].put(twist(v, omega, r.cmd_type.value, frame_id=r.cmd_frame_id,
                                    stamp_ns=time.time_ns()))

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
