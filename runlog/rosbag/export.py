"""``swarm log export LOG --ros2 DIR``: a run's log as a ROS 2 bag (rosbag2: ``metadata.yaml``
and one MCAP file, CDR payloads with ``ros2msg`` schemas and Jazzy type hashes), written by
rosbags' rosbag2 :class:`~rosbags.rosbag2.Writer`, so ``ros2 bag info``/``play``, RViz,
Foxglove's ROS panels and rosbags scripts take it as it is.

Topics (``<i>`` a robot id, ``<l>`` a virtual leader id; every frame under ``world``):

- ``/tf`` (tf2_msgs/msg/TFMessage): ``world`` → ``robot<i>`` and ``world`` → ``leader<l>``,
  every tick;
- ``/robot<i>/pose`` (geometry_msgs/msg/PoseStamped): the true pose, every tick; with
  ``[realism]`` sensing or a ROS 2 plant also ``/robot<i>/sensed_pose``, the reading the
  robot's agent was told (its RobotState; a ROS 2 robot's reading is all the run knows of
  it, so there both topics hold the states);
- ``/robot<i>/cmd_vel`` (geometry_msgs/msg/TwistStamped, frame ``robot<i>``): every wheel
  command as the (u, ω) eq. (2) gives for it after the wheel limit, m/s and rad/s; with
  ``[safety]`` also ``/robot<i>/cmd_vel_nominal``, the controller's (u, ω) before the safety
  filter (and before the wheel limit), and ``/swarm/safety`` (DiagnosticArray), a status per
  command the filter changed (WARN; ERROR where it stopped the robot) with both (u, ω);
- ``/leader<l>/pose`` (PoseStamped): every reference of virtual leader l;
- ``/formation/markers`` (visualization_msgs/msg/MarkerArray), at most :data:`MARKER_RATE`
  per sim second: each robot's arrow and R_s rim and each leader's arrow, frame-locked in
  their own frames (so they move with ``/tf`` at every tick), and the links between robots
  within R_s, coloured by their distance to r_d (:func:`.messages.link_colour`), and the
  outline of each ``[[obstacles]]`` entry;
- ``/swarm/events`` (diagnostic_msgs/msg/DiagnosticArray): every Event a role published, one
  status each (level by kind, name ``<role> <id>``, hardware id the robot it is about);
  ``/swarm/summary`` (DiagnosticArray): the run's summary once, at its end. DiagnosticArray
  because it is ROS's standard record of "something happened, this bad, with these values":
  rqt's runtime monitor and Foxglove's Diagnostics panel read it;
- the ROS 2 messages the recorder kept verbatim (a ROS 2 plant's odometry and commands,
  channels in CDR with ``ros2msg`` schemas), copied byte for byte.

The config TOML and the run's facts are in the bag's ``custom_data``. Units: metres (the
config's ``run.length_unit``, or a ROS 2 run's ``[ros2] metres_per_unit``, or the caller's
override), yaw along REP 103 (θ + π/2: θ = 0 is the config's +y). Stamps (bag time and
every header): the run's time — in lockstep the log's sim time (the recording's time base
plus t), in realtime the run's router's stamp of the message (the log's publish time).

Streaming: the config and the message count come from the log's summary; its messages are
then read once, in file order, one chunk at a time with every chunk's CRC checked (no list
of the log's messages is held); a tick is written once its states are complete (as
:mod:`runlog.derive` completes them).
"""

from __future__ import annotations

import math
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.well_known import MessageEncoding, SchemaEncoding
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.rosbag2.errors import WriterError
from tqdm import tqdm

from bus.ros2.messages import TYPESTORE, encode, twist
from swarm.analysis.metrics import format_summary, summarize
from swarm.config.model import Config, Mode
from swarm.config.obstacles import outline
from swarm.config.ros2 import PlantKind
from swarm.law.params import Body
from swarm.law.physics import applied
from swarm.law.ros2_frame import FrameMap
from swarm.sim.trajectory import NoStates, TrajectoryBuilder
from swarm.wire.codec import decode
from swarm.wire.keys import Kind, parse
from swarm.wire.messages import (
    NO_PEER,
    Event,
    EventKind,
    LeaderRef,
    Message,
    MessageError,
    RobotState,
    TruePose,
    WheelCommand,
)

from ..derive import TICK_LAG, metres_per_unit
from ..logfile import LogError, log_file
from ..metadata import recording_in
from ..readout import READ_ERRORS
from . import messages as ros
from .source import log_messages, log_summary

__all__ = ["MARKER_RATE", "Export", "export"]

ROS2_VERSION = Writer.VERSION_LATEST
"""The rosbag2 format version written: the latest rosbags' writer knows (9)."""
MARKER_RATE = 10.0
"""Marker arrays per sim second at most (the arrows and rims still follow ``/tf`` at every
tick: they are frame-locked). Every tick would be 100 arrays per second for a 0.01 s tick,
half a millisecond of serialisation each."""

_WARN = frozenset({EventKind.MISSED_DEADLINE, EventKind.MALFORMED, EventKind.STALE_COMMAND,
                   EventKind.ROBOT_LOST, EventKind.UNRESPONSIVE, EventKind.FAULT,
                   EventKind.STALE_POSE, EventKind.FOREIGN_DRIVER})
_ERROR = frozenset({EventKind.COLLISION, EventKind.POSE_JUMP, EventKind.SAFETY_STOP,
                    EventKind.OBSTACLE_CONTACT})


@dataclass
class Export:
    """What an export wrote."""

    path: Path
    config: Config
    counts: dict[str, int] = field(default_factory=dict)
    """Messages per topic."""
    seconds: float = 0.0
    metres_per_unit: float = 1.0

    @property
    def messages(self) -> int:
        return sum(self.counts.values())


def scale_of(cfg: Config, override: float | None) -> float:
    """Metres per config unit: the override, a ROS 2 run's ``[ros2] metres_per_unit``, or
    the config's ``run.length_unit``; a :class:`LogError` naming what to give otherwise."""
    if override is not None:
        return override
    if cfg.robot_ids_on(PlantKind.ROS2):  # real robots (all, or beside virtual ones)
        return cfg.ros2.metres_per_unit
    m = metres_per_unit(cfg.run.length_unit)
    if m is None:
        raise LogError(f"run.length_unit {cfg.run.length_unit!r} is not a unit this knows: "
                       "give --metres-per-unit")
    return m


_Robot = tuple[int, ros.RosPose, RobotState | TruePose]
"""A robot of a tick: its id, its pose in the bag's frame, the pose it is from."""


@dataclass
class _Tick:
    states: dict[int, tuple[RobotState, int]] = field(default_factory=dict)
    truth: dict[int, TruePose] = field(default_factory=dict)
    refs: dict[int, LeaderRef] = field(default_factory=dict)
    stamp: int = 0


class _Bag:
    """The rosbag2 being written: a connection per topic on first use, counted."""

    def __init__(self, writer: Writer, verbatim: frozenset[str]) -> None:
        self.writer = writer
        self.verbatim = verbatim
        """The topics of the ROS 2 messages the log kept verbatim: a topic of the same name
        made here (``/robot<i>/cmd_vel`` of a robot commanded on that topic) is left out,
        the robots' own messages are the bag's."""
        self._conns: dict[str, Any] = {}
        self.counts: dict[str, int] = {}

    def write(self, topic: str, ros_type: str, stamp: int, msg: Any) -> None:
        if topic not in self.verbatim:
            self.raw(topic, ros_type, stamp, encode(msg, ros_type))

    def raw(self, topic: str, ros_type: str, stamp: int, data: bytes,
            msgdef: str | None = None) -> None:
        conn = self._conns.get(topic)
        if conn is None:
            if msgdef is None:
                conn = self.writer.add_connection(topic, ros_type, typestore=TYPESTORE)
            else:
                conn = self.writer.add_connection(topic, ros_type, msgdef=msgdef,
                                                  rihs01=TYPESTORE.hash_rihs01(ros_type))
            self._conns[topic] = conn
            self.counts[topic] = 0
        self.writer.write(conn, stamp, data)
        self.counts[topic] += 1


class _Exporter:
    """Wire messages in (file order), ROS 2 messages out."""

    def __init__(self, cfg: Config, bag: _Bag, scale: float) -> None:
        self.cfg, self.bag = cfg, bag
        self.frame = FrameMap(0.0, 0.0, 0.0, scale)
        self.scale = scale
        self.lockstep = cfg.run.mode is Mode.LOCKSTEP
        self.sensed = bool(cfg.robot_ids_on(PlantKind.ROS2)) or cfg.realism.senses
        """A robot is told other than its true pose: /robot<i>/sensed_pose is written."""
        self.truth = bool(cfg.robot_ids_on(PlantKind.SIM)) and cfg.realism.plant
        """The world logs each robot's true pose beside its reading (``robot/<i>/truth``)."""
        self.pending: dict[int, _Tick] = {}
        self.done = -1
        self.refs: dict[int, LeaderRef] = {}
        """Each leader's latest reference (realtime: the leader keeps its own ticks, so a
        tick's frames take the latest; lockstep: each tick's own, as :mod:`runlog.derive`)."""
        self.period = max(1, round(1.0 / (MARKER_RATE * cfg.run.dt)))
        self.trajectory = TrajectoryBuilder()
        self.last_stamp = 0

    def stamp(self, log_time: int, publish_time: int) -> int:
        """The run's time of a message: its log time in lockstep (the recording's base plus
        its sim time), the router's stamp in realtime."""
        s = log_time if self.lockstep else publish_time
        self.last_stamp = max(self.last_stamp, s)
        return s

    def frame_of(self, x: float, y: float, theta: float) -> ros.RosPose:
        """A config pose in the bag's frame (metres, REP 103 yaw)."""
        return self.frame.to_ros(x, y, theta)

    # -- input ------------------------------------------------------------------------------

    def feed(self, msg: Message, stamp: int) -> None:
        self.trajectory.add(msg)
        if isinstance(msg, RobotState):
            self._complete(msg.tick - TICK_LAG)
            tick = self._tick(msg.tick)
            if tick is not None:
                tick.states[msg.id] = (msg, stamp)
                tick.stamp = max(tick.stamp, stamp)
        elif isinstance(msg, TruePose):
            tick = self._tick(msg.tick)
            if tick is not None:
                tick.truth[msg.id] = msg
        elif isinstance(msg, LeaderRef):
            self.refs[msg.id] = msg
            if self.lockstep and (tick := self._tick(msg.tick)) is not None:
                tick.refs[msg.id] = msg
            self.bag.write(f"/leader{msg.id}/pose", ros.POSE_STAMPED, stamp,
                           ros.pose_stamped(stamp, self.frame_of(msg.x, msg.y, msg.theta)))
        elif isinstance(msg, WheelCommand):
            self._command(msg, stamp)
        elif isinstance(msg, Event):
            self._event(msg, stamp)

    def _tick(self, k: int) -> _Tick | None:
        if k <= self.done:
            return None  # a state of a tick already written (a late duplicate)
        return self.pending.setdefault(k, _Tick())

    def finish(self) -> None:
        self._complete(max(self.pending, default=-1))
        self._summary()

    # -- per tick ---------------------------------------------------------------------------

    def _complete(self, upto: int) -> None:
        for k in sorted(k for k in self.pending if k <= upto):
            tick = self.pending.pop(k)
            if tick.states:
                self._write_tick(k, tick)
            self.done = max(self.done, k)

    def _write_tick(self, k: int, tick: _Tick) -> None:
        ns = tick.stamp
        robots: list[_Robot] = []
        for i in sorted(tick.states):
            state, stamp = tick.states[i]
            true = tick.truth.get(i, state) if self.truth else state
            p = self.frame_of(true.x, true.y, true.theta)
            robots.append((i, p, true))
            self.bag.write(f"/robot{i}/pose", ros.POSE_STAMPED, stamp,
                           ros.pose_stamped(stamp, p))
            if self.sensed:
                read = self.frame_of(state.x, state.y, state.theta)
                self.bag.write(f"/robot{i}/sensed_pose", ros.POSE_STAMPED, stamp,
                               ros.pose_stamped(stamp, read))
        refs = tick.refs if self.lockstep else self.refs
        leaders = [(lid, self.frame_of(r.x, r.y, r.theta)) for lid, r in sorted(refs.items())]
        frames = [(f"robot{i}", p) for i, p, _ in robots]
        frames += [(f"leader{lid}", p) for lid, p in leaders]
        self.bag.write("/tf", ros.TF_MESSAGE, ns, ros.tf_message(ns, frames))
        if k % self.period == 0:
            self._markers(ns, robots, leaders)

    def _markers(self, ns: int, robots: list[_Robot],
                 leaders: list[tuple[int, ros.RosPose]]) -> None:
        pot = self.cfg.potential
        links: list[ros.Link] = []
        for a, (_, pa, sa) in enumerate(robots):
            for _, pb, sb in robots[a + 1:]:
                d = math.dist((sa.x, sa.y), (sb.x, sb.y))
                if d < pot.R_s:
                    links.append((pa, pb, d))
        m = self.scale
        obstacles = [[self.frame_of(x, y, 0.0) for x, y in outline(ob)]
                     for ob in self.cfg.obstacles]
        self.bag.write("/formation/markers", ros.MARKER_ARRAY, ns, ros.formation_markers(
            ns, [i for i, _, _ in robots], [lid for lid, _ in leaders], links,
            size=pot.r_d * m, sensing=pot.R_s * m, r_d=pot.r_d, band=pot.band_halfwidth,
            obstacles=obstacles))

    # -- per message ------------------------------------------------------------------------

    def _command(self, cmd: WheelCommand, stamp: int) -> None:
        """Eq. (2) of the wheel speeds after the wheel limit, as the world applies them."""
        u, omega = applied(cmd.w_left, cmd.w_right, Body.of(self.cfg))
        self.bag.write(f"/robot{cmd.id}/cmd_vel", ros.TWIST_STAMPED, stamp,
                       twist(u * self.scale, omega, ros.TWIST_STAMPED,
                             frame_id=f"robot{cmd.id}", stamp_ns=stamp))
        if self.cfg.safety is not None:
            self._safety(cmd, stamp)

    def _safety(self, cmd: WheelCommand, stamp: int) -> None:
        """The controller's command before the safety filter, and the filter's changes."""
        self.bag.write(f"/robot{cmd.id}/cmd_vel_nominal", ros.TWIST_STAMPED, stamp,
                       twist(cmd.nominal_u * self.scale, cmd.nominal_omega, ros.TWIST_STAMPED,
                             frame_id=f"robot{cmd.id}", stamp_ns=stamp))
        if cmd.intervened:
            self.bag.write("/swarm/safety", ros.DIAGNOSTIC_ARRAY, stamp, ros.diagnostics(
                stamp, ros.ERROR if cmd.stopped else ros.WARN, f"agent {cmd.id}",
                "stopped" if cmd.stopped else "intervened", f"robot{cmd.id}",
                [("tick", str(cmd.tick)), ("t", repr(cmd.t)),
                 ("nominal_u", repr(cmd.nominal_u)), ("nominal_omega", repr(cmd.nominal_omega)),
                 ("u", repr(cmd.u)), ("omega", repr(cmd.omega))]))

    def _event(self, ev: Event, stamp: int) -> None:
        level = (ros.ERROR if ev.kind in _ERROR else ros.WARN if ev.kind in _WARN else ros.OK)
        robot = "" if ev.peer == NO_PEER else f"robot{ev.peer}"
        self.bag.write("/swarm/events", ros.DIAGNOSTIC_ARRAY, stamp, ros.diagnostics(
            stamp, level, f"{ev.role} {ev.id}", ev.kind.value, robot,
            [("tick", str(ev.tick)), ("t", repr(ev.t)), ("peer", str(ev.peer)),
             ("detail", ev.detail)]))

    def _summary(self) -> None:
        try:
            s = summarize(self.trajectory.build(self.cfg))
        except NoStates:
            return
        unit = self.cfg.run.length_unit
        values = [("length_unit", unit), ("robots", str(s.robots)),
                  ("duration_s", repr(s.duration)), ("r_d", repr(s.r_d)),
                  ("band", repr(s.band)), ("c", repr(s.c)),
                  ("settle_time_s", "never" if s.settle_time is None else repr(s.settle_time)),
                  ("min_distance", repr(s.min_distance)),
                  ("min_pair", f"{s.min_pair[0]}-{s.min_pair[1]}"),
                  ("min_time_s", repr(s.min_time))]
        values += [(f"final_distance_{a}_{b}", repr(d)) for a, b, d in s.pairs]
        for lid, fid, final, worst in s.tracking:
            values += [(f"leader{lid}_robot{fid}_ep_final", repr(final)),
                       (f"leader{lid}_robot{fid}_ep_max_last_quarter", repr(worst))]
        if s.safety is not None:
            values += [("safety_radius", repr(s.safety.radius)),
                       ("safety_intervened", str(s.safety.intervened)),
                       ("safety_stopped", str(s.safety.stopped))]
        if s.orientation_error is not None:
            values += [("orientation_error_final_deg", repr(math.degrees(s.orientation_error[0]))),
                       ("orientation_error_max_last_quarter_deg",
                        repr(math.degrees(s.orientation_error[1])))]
        text = format_summary(s)
        values.append(("summary", text))
        level = ros.ERROR if s.min_distance <= s.c else ros.OK
        ns = self.last_stamp
        self.bag.write("/swarm/summary", ros.DIAGNOSTIC_ARRAY, ns, ros.diagnostics(
            ns, level, "swarm summary", text.splitlines()[0], "", values))


def export(log_path: str | Path, out: str | Path, *, metres: float | None = None,
           progress: bool = False) -> Export:
    """Write the finished log at ``log_path`` as the rosbag2 directory ``out`` (new), in
    one pass over its messages.

    Raises :class:`LogError` (one line; nothing left behind) for a log that is unfinished,
    damaged or without its config, an unknown length unit without ``metres``, or a
    directory that exists or cannot be made."""
    t0 = time.perf_counter()
    src, dst = log_file(log_path), Path(out)
    if dst.exists():
        raise LogError(f"{dst}: exists already (the bag is written into a new directory)")
    cfg, head, total, verbatim = log_summary(src)
    scale = scale_of(cfg, metres)
    writer = Writer(dst, version=ROS2_VERSION, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    rec = recording_in(head.metadata)
    for key, value in {
        "swarm.config.toml": (head.attachment("config.toml") or b"").decode("utf-8"),
        "swarm.run_id": rec.get("run_id", ""),
        "swarm.mode": cfg.run.mode.value,
        "swarm.stamps": ("sim time: the recording's start (whole second) + t" if
                         cfg.run.mode is Mode.LOCKSTEP else "the run's router's stamps"),
        "swarm.metres_per_unit": repr(scale),
        "swarm.source_log": str(src),
    }.items():
        writer.set_custom_data(key, value)
    try:
        writer.open()
    except (WriterError, OSError) as err:
        raise LogError(f"{dst}: cannot write ({err})") from None
    bag = _Bag(writer, verbatim)
    ex = _Exporter(cfg, bag, scale)
    n = 0
    try:
        with tqdm(total=total, desc="export", unit="msg", disable=not progress, leave=False,
                  mininterval=0.5) as bar:
            for schema, channel, m in log_messages(src):
                n += 1
                if n % 4096 == 0:
                    bar.update(4096)
                _take(ex, bag, schema, channel, m)
        if n != total:
            raise LogError(f"{src}: damaged: its summary counts {total:,} messages, it holds "
                           f"{n:,}; `swarm log recover` salvages the rest")
        ex.finish()
        writer.close()
    except BaseException as err:
        writer.abort()
        shutil.rmtree(dst, ignore_errors=True)
        if isinstance(err, READ_ERRORS):
            raise LogError(f"{src}: damaged after {n:,} messages ({err}); `swarm log "
                           "recover` salvages the rest") from None
        if isinstance(err, OSError):
            raise LogError(f"{dst}: cannot write ({err.strerror})") from None
        raise
    return Export(dst, cfg, dict(bag.counts), time.perf_counter() - t0, scale)


_WANTED = frozenset({Kind.STATE, Kind.TRUTH, Kind.REF, Kind.CMD, Kind.EVENT})


def _take(ex: _Exporter, bag: _Bag, schema: Any, channel: Any, m: Any) -> None:
    """One message of the log: a wire message of a kind the bag holds, or a ROS 2 message
    the recorder kept verbatim."""
    if (channel.message_encoding == MessageEncoding.CDR and schema is not None
            and schema.encoding == SchemaEncoding.ROS2):
        bag.raw(channel.topic, schema.name, ex.stamp(m.log_time, m.publish_time), m.data,
                msgdef=schema.data.decode())
        return
    key = parse(channel.topic)
    if key is None or key.kind not in _WANTED or key.model is None:
        return
    try:
        msg = decode(key.model, m.data, channel.topic)
    except MessageError:
        return  # the recorder keeps only what decoded; a stray payload is not the run's
    ex.feed(msg, ex.stamp(m.log_time, m.publish_time))

