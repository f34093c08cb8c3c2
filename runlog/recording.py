"""One recording: samples in (decoded by the caller), one MCAP file out. No Zenoh, no threads.

The recorder process feeds it from its writer loop; tests and ``swarm log`` tools can feed it
directly. Log time (``log_time`` of every MCAP message):

- lockstep: the recording's start (wall clock, ns since the Unix epoch, rounded down to a
  whole second: ``log_time_base_ns``) plus the message's sim time ``t``. So a viewer shows
  the date and time of the run, plays it in sim time, and ``log_time - log_time_base_ns`` is
  the sim time exactly (in ns); ``t`` stays in every message. A sample without one
  (malformed, liveliness) gets the latest sim time seen;
- realtime: the wall clock at receipt, in ns since the Unix epoch.

``publish_time`` of a wire message is when the run's router took it in (the Zenoh timestamp
it stamped the sample with, :data:`bus.link.OnStamped`), else the wall clock at receipt;
of a derived record, the wall clock at receipt of what it was derived from. The realtime
commands' timing is computed on the router's stamps too, so the recorder's own scheduling
delays do not count as the robots'. The file's ``swarm.recording`` metadata says which is
which, and which channels are in metres (the 3D ones) and which in
the config's length unit (the wire and the plots).
"""

from __future__ import annotations

import importlib.metadata
import math
import time
from collections.abc import Sequence
from typing import Any, NamedTuple

from mcap.well_known import MessageEncoding, SchemaEncoding

import swarm
from swarm.config.model import Config, Mode
from swarm.config.ros2 import PlantKind
from swarm.sim.trajectory import TrajectoryBuilder
from swarm.wire.codec import decode, decode_any, encode, model_schema_bytes, schema_name
from swarm.wire.keys import Keys, Kind, model_for, parse
from swarm.wire.messages import Message, MessageError, WheelCommand, WorldClock

from .derive import METRIC_TOPICS, Deriver, Record
from .logfile import LogWriter
from .metadata import (
    CONFIG,
    CONTROLLER,
    OVERRIDES,
    PLANT,
    RECORDING,
    RECORDING_END,
    TIMING,
    ControllerRecord,
    PlantRecord,
    RecordingEndRecord,
    RecordingRecord,
)
from .topics import Malformed, Membership

__all__ = ["FLUSH_INTERVAL", "Liveliness", "Recording",
           "RosSample", "Sample", "decode_sample"]

FLUSH_INTERVAL = 0.5
"""Wall seconds between chunk flushes at most (the promise is: at least every second)."""

_PAYLOAD_HEAD = 256
_MAX_NS = (1 << 64) - 1


class Sample(NamedTuple):
    """A received data sample: decoded, or why not."""

    topic: str
    """Key relative to the run root."""
    payload: bytes
    wall: int
    message: Message | None
    error: str | None
    """Why the payload is not the message the key promises (None when it is, or when the
    key's shape is unknown)."""
    stamp: int | None = None
    """The router's timestamp of the sample (ns since the Unix epoch), if it has one."""

    @property
    def published(self) -> int:
        """When it was published as far as the run can tell: the router's stamp, else the
        wall clock at receipt."""
        return self.wall if self.stamp is None else self.stamp


class Liveliness(NamedTuple):
    topic: str
    alive: bool
    wall: int


class RosSample(NamedTuple):
    """A ROS 2 message heard on the robots' router (a ROS 2 plant's odometry or command),
    kept as it came: its CDR bytes on the channel named by its topic, with a ros2msg schema."""

    topic: str
    """The ROS topic, fully qualified (``/robot1/odom``)."""
    ros_type: str
    """``nav_msgs/msg/Odometry``: the schema's name."""
    definition: bytes
    """The type's ros2msg definition (the schema's data)."""
    payload: bytes
    wall: int
    stamp: int | None = None
    """The robots' router's timestamp of it (ns since the Unix epoch), if it has one."""


def _zenoh_version() -> str:
    try:
        return importlib.metadata.version("eclipse-zenoh")
    except importlib.metadata.PackageNotFoundError:
        return ""


def decode_sample(topic: str, payload: bytes, wall: int) -> Sample:
    """A payload decoded by the shape of its key, for what feeds a :class:`Recording`
    directly (tests, tools; the recorder's own samples come decoded by
    :meth:`bus.role.Role.subscribe_raw`)."""
    model = model_for(topic)
    if model is None:
        return Sample(topic, payload, wall, None, None)
    try:
        return Sample(topic, payload, wall, decode(model, payload, topic), None)
    except MessageError as err:
        return Sample(topic, payload, wall, None, str(err))


def _flatten(prefix: str, value: Any, out: dict[str, str]) -> None:
    if isinstance(value, dict) and value:
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    else:
        out[prefix] = value if isinstance(value, str) else encode(value).decode()


def config_metadata(cfg: Config) -> dict[str, str]:
    """The parsed config as dotted keys -> values in the codec's encoding (lists stay
    whole)."""
    out: dict[str, str] = {}
    _flatten("", cfg.model_dump(mode="json"), out)
    return out


def plant_metadata(cfg: Config) -> PlantRecord:
    """Which robots are real (driven over ROS 2) and which virtual (simulated by the world),
    as id lists in the codec's encoding."""
    return PlantRecord(real=encode(cfg.robot_ids_on(PlantKind.ROS2)).decode(),
                       virtual=encode(cfg.robot_ids_on(PlantKind.SIM)).decode())


def controller_metadata(cfg: Config) -> ControllerRecord:
    """A user controller's name, source file, source SHA-256 and parameters (the codec's
    encoding), so ``swarm replay --verify`` can find it and know it is the same code; empty
    for the paper's law."""
    c = cfg.controller
    if c is None:
        return ControllerRecord()
    src = c.source
    return ControllerRecord(function=c.function, path=str(src.path), sha256=src.sha256,
                            module=src.module, params=encode(c.params).decode(),
                            budget=repr(c.budget))


class Recording:
    """One run's log as it is recorded: each sample heard (with its key, payload and stamp)
    written to the MCAP file with the channels derived from it, counted, and with
    ``keep_trajectory`` kept for the run's trajectory; no Zenoh, no threads (the recorder
    role feeds it)."""

    def __init__(
        self,
        writer: LogWriter,
        cfg: Config,
        *,
        run_id: str,
        config_text: bytes,
        config_path: str = "",
        endpoint: str = "",
        keep_trajectory: bool = False,
        overrides: Sequence[str] = (),
    ) -> None:
        self.writer = writer
        self.cfg = cfg
        self.overrides = list(overrides)
        """The ``--set PATH=VALUE`` texts ``cfg`` was loaded with (``swarm.overrides``)."""
        self.run_id = run_id
        self.lockstep = cfg.run.mode == Mode.LOCKSTEP
        started = time.time_ns()
        self.time_base_ns = started - started % 1_000_000_000 if self.lockstep else 0
        """Lockstep: log time = time_base_ns + sim time (ns); 0 in realtime."""
        self.deriver = Deriver(cfg, time_base_ns=self.time_base_ns)
        self.trajectory = TrajectoryBuilder() if keep_trajectory else None
        """With ``keep_trajectory``: the recorded states, commands and references, for the
        run's Trajectory."""
        self._sim_ns = 0
        self._final_live: set[int] = set()
        self._last_commands: set[int] = set()
        """The robots whose command of the run's last tick is written."""
        self._last_flush = time.monotonic()
        self.counts = {"samples": 0, "malformed": 0, "unknown_key": 0, "liveliness": 0,
                       "ros2": 0}
        unit = cfg.run.length_unit
        metric = self.deriver.metric
        record: RecordingRecord = {
            "run_id": run_id,
            "key_prefix": Keys(run_id).key(""),
            "mode": cfg.run.mode.value,
            "log_time": "start_plus_sim_time_ns" if self.lockstep else "wall_time_ns",
            "log_time_base_ns": str(self.time_base_ns),
            "log_time_description": (
                "recording start (wall clock, whole second: log_time_base_ns) + message sim "
                "time t, in ns (lockstep); t is in every message" if self.lockstep
                else "wall clock at receipt, ns since the Unix epoch (realtime)"),
            "publish_time": ("wire messages: the run's router's timestamp (when it took the "
                             "message in), else the wall clock at receipt; derived records: "
                             "the wall clock at receipt; ns since the Unix epoch"),
            "length_unit": unit,
            "units_raw": f"every other channel (the wire's, /plot/*): {unit}",
            "units_3d": (f"{', '.join(METRIC_TOPICS)}: m (converted from {unit})" if metric
                         else f"{', '.join(METRIC_TOPICS)}: {unit} (unknown length unit, "
                              "not converted)"),
            "metres_per_length_unit": repr(self.deriver.scale) if metric else "",
            "software_version": swarm.__version__,
            "zenoh_version": _zenoh_version(),
            "config_file": config_path,
            "endpoint": endpoint,
            "started_wall_ns": str(started),
        }
        writer.metadata(RECORDING, record)
        writer.metadata(CONFIG, config_metadata(cfg))
        writer.metadata(PLANT, plant_metadata(cfg))
        if cfg.controller is not None:
            writer.metadata(CONTROLLER, controller_metadata(cfg))
        if overrides:  # the attachment is the file verbatim; these were set on top of it
            writer.metadata(OVERRIDES, {str(k): o for k, o in enumerate(overrides)})
        writer.attachment("config.toml", "application/toml", config_text, started)
        writer.flush()

    # -- input ------------------------------------------------------------------------------

    def add(self, item: Sample | Liveliness | RosSample) -> bool:
        """Write ``item``; True when it is the world's end of the run."""
        if isinstance(item, Sample) and isinstance(item.message, WorldClock) \
                and item.message.final:
            return self._end_marker(item, item.message)
        if isinstance(item, Liveliness):
            self._liveliness(item)
        elif isinstance(item, RosSample):
            self._ros(item)
        elif item.message is not None:
            self._message(item, item.message)
        elif item.error is not None:
            self._malformed(item, item.error)
        else:
            self._unknown(item)
        return False

    def _log_time(self, t: float | None, wall: int) -> int:
        if not self.lockstep:
            return wall
        if t is not None and math.isfinite(t) and 0 <= t * 1e9 <= _MAX_NS - self.time_base_ns:
            ns = round(t * 1e9)
            self._sim_ns = max(self._sim_ns, ns)
            return self.time_base_ns + ns
        return self.time_base_ns + self._sim_ns

    def _seconds(self, ns: int) -> float:
        """A log time as the records' ``t``: sim seconds (lockstep) or wall seconds."""
        return (ns - self.time_base_ns) / 1e9

    def _end_marker(self, s: Sample, clock: WorldClock) -> bool:
        """The world's final clock ends the recording. One that disagrees with the config
        (not at its last tick) is kept, and reported as a diagnostic, but ends nothing."""
        self._message(s, clock)
        if clock.tick == self.cfg.steps:
            self._final_live = set(clock.live)
            return True
        self._malformed(s, f"{s.topic}: a final clock at tick {clock.tick}, but the run has "
                           f"{self.cfg.steps} ticks: not taken as the end of the run")
        return False

    @property
    def last_commands_missing(self) -> set[int]:
        """Lockstep, after the final clock: the live robots whose command of the last tick is
        not in the log yet. The world publishes its final clock once it has them, but they
        come to the recorder from the agents, the clock from the world: the router may hand
        the clock on first."""
        return self._final_live - self._last_commands if self.lockstep else set()

    def _message(self, s: Sample, msg: Message) -> None:
        self.counts["samples"] += 1
        if isinstance(msg, WheelCommand) and msg.tick == self.cfg.steps:
            self._last_commands.add(msg.id)
        model = type(msg)
        ns = self._log_time(getattr(msg, "t", None), s.wall)
        self._write(s.topic, schema_name(model), model_schema_bytes(model), ns, s.payload,
                    s.published)
        for rec in self.deriver.feed(msg, ns, s.wall, s.stamp):
            self._write_record(rec, s.wall)
        if self.trajectory is not None:
            self.trajectory.add(msg)

    def _malformed(self, s: Sample, error: str) -> None:
        self.counts["malformed"] += 1
        ns = self._log_time(None, s.wall)
        rec = Malformed(key=s.topic, t=self._seconds(ns), error=error, size=len(s.payload),
                        payload=s.payload[:_PAYLOAD_HEAD].decode("utf-8", "replace"),
                        count=self.counts["malformed"])
        self._write("/diagnostics/malformed", schema_name(Malformed),
                    model_schema_bytes(Malformed), ns, encode(rec), s.wall)

    def _unknown(self, s: Sample) -> None:
        """A key of no known shape: kept on its own schemaless channel if it is in the
        wire's encoding."""
        try:
            decode_any(s.payload)
        except MessageError:
            self._malformed(s, f"{s.topic}: unknown key, and the payload is not JSON")
            return
        self.counts["unknown_key"] += 1
        self._write(s.topic, "", None, self._log_time(None, s.wall), s.payload, s.published)

    def _liveliness(self, item: Liveliness) -> None:
        self.counts["liveliness"] += 1
        key = parse(item.topic)
        role, rid = ((key.role, str(key.id)) if key is not None and key.kind is Kind.ALIVE
                     and key.role is not None else (item.topic, ""))
        ns = self._log_time(None, item.wall)
        rec = Membership(key=item.topic, role=role, id=rid, alive=item.alive,
                         t=self._seconds(ns))
        self._write("/diagnostics/liveliness", schema_name(Membership),
                    model_schema_bytes(Membership), ns, encode(rec), item.wall)

    def _ros(self, s: RosSample) -> None:
        self.counts["ros2"] += 1
        cid = self.writer.channel(s.topic, s.ros_type, s.definition, encoding=MessageEncoding.CDR,
                                  schema_encoding=SchemaEncoding.ROS2)
        self.writer.write(cid, self._log_time(None, s.wall), s.payload,
                          s.wall if s.stamp is None else s.stamp)

    # -- output -----------------------------------------------------------------------------

    def _write(self, topic: str, name: str, schema: bytes | None, ns: int, data: bytes,
               wall: int) -> None:
        cid = self.writer.channel(topic, name, schema)
        self.writer.write(cid, ns, data, wall)

    def _write_record(self, rec: Record, wall: int) -> None:
        self._write(rec.topic, rec.schema_name, rec.schema, rec.log_time, rec.data, wall)

    def maybe_flush(self) -> None:
        """Flush the chunk in progress if the last flush is FLUSH_INTERVAL old."""
        now = time.monotonic()
        if now - self._last_flush >= FLUSH_INTERVAL:
            self.writer.flush()
            self._last_flush = now

    def finish(self, reason: str, refused: dict[str, int] | None = None) -> None:
        """Derive what is pending, write the closing metadata, the summary and the footer.

        ``refused``: the payloads the receiving role refused, by "topic (reason)"."""
        wall = time.time_ns()
        for rec in self.deriver.finish():
            self._write_record(rec, wall)
        c = self.counts
        end: RecordingEndRecord = {
            "samples": str(c["samples"]), "malformed": str(c["malformed"]),
            "unknown_key": str(c["unknown_key"]), "liveliness": str(c["liveliness"]),
            "ros2": str(c["ros2"]),
            "late": str(self.deriver.late),
            "messages_written": str(self.writer.messages),
            "stopped_by": reason,
            "refused": encode(dict(sorted((refused or {}).items()))).decode(),
            "finished_wall_ns": str(wall),
        }
        self.writer.metadata(RECORDING_END, end)
        if self.deriver.timing is not None:
            self.writer.metadata(TIMING, self.deriver.timing.metadata())
        self.writer.finish()
