"""``swarm log info`` and ``swarm log recover``."""

from __future__ import annotations

import re
from datetime import UTC, datetime
from pathlib import Path

from swarm.analysis.metrics import format_summary, summarize
from swarm.analysis.timing import format_timing
from swarm.config.argtypes import output_problem
from swarm.config.model import Config, Mode
from swarm.config.ros2 import PlantKind
from swarm.wire.codec import decode, decode_any
from swarm.wire.messages import NO_PEER, Event, EventKind, MessageError

from .layout import fits_shipped, shipped_layout_path
from .logfile import LogError, LogReadout, LogWriter, read_log
from .metadata import (
    RECOVERY,
    TIMING,
    RecoveryRecord,
    controller_in,
    recording_end_in,
    recording_in,
    time_base_ns,
)
from .readback import config_of, logged_messages, overrides_in, trajectory_of
from .realism import format_sensed, sensed_errors
from .topics import is_wire, trajectory_topic

__all__ = ["describe", "foxglove_hint", "recover"]


def _natural(topic: str) -> list[int | str]:
    """Sort key putting robot/2 before robot/10 (strings and ints alternate: comparable)."""
    return [int(p) if k % 2 else p for k, p in enumerate(re.split(r"(-?\d+)", topic))]


def _seconds(ns: int, wall: bool, base: int = 0) -> str:
    """A log time: a UTC date (realtime), or sim seconds and the date they map to (lockstep:
    log time = base + sim time; base 0 in logs written before the time base)."""
    if wall:
        return datetime.fromtimestamp(ns / 1e9, tz=UTC).isoformat(timespec="milliseconds")
    if base:
        when = datetime.fromtimestamp(ns / 1e9, tz=UTC).isoformat(timespec="milliseconds")
        return f"{(ns - base) / 1e9:.3f} s ({when})"
    return f"{ns / 1e9:.3f} s"


def foxglove_hint(log_path: str | Path, cfg: Config | None = None) -> list[str]:
    """How to open the log in Foxglove Studio with the shipped layout (or, when the log's
    robots and leaders are not the shipped layout's, how to write one for it)."""
    lines = [
        "foxglove: open the file in Foxglove Studio (Open local file, or drag it in), then "
        "Layouts > Import layout:",
        f"  {shipped_layout_path()}",
        "  (3D in metres: robots, virtual leaders, links within R_s, tracking errors; plots: "
        "distances with r_d and band, |E_p|, potential V)",
    ]
    if cfg is not None and not fits_shipped(cfg):
        lines.append("  that layout plots the robots and leaders of configs/two_leaders.toml; "
                     "write one for this log: python -m runlog.layout "
                     f"{log_path} LAYOUT.json")
    return lines


def _refused(text: str) -> list[str]:
    """The recorder's refusals (the roles' own checks) by key and reason, if it made any."""
    try:
        refused = decode_any(text.encode()) if text else {}
    except MessageError:
        return [f"refused by the recorder: unreadable ({text[:80]!r})"]
    if not isinstance(refused, dict) or not refused:
        return []
    total = sum(n for n in refused.values() if isinstance(n, int))
    return [f"refused by the recorder: {total:,}, by key (reason):",
            *(f"  {key}  {n:>8,}" for key, n in refused.items())]


def describe(path: str | Path, *, show_config: bool = False) -> str:
    """The text ``swarm log info`` prints."""
    log = read_log(path, keep=lambda t: trajectory_topic(t) or t in _INCIDENT_TOPICS)
    rec = recording_in(log.metadata)
    end = recording_end_in(log.metadata)
    wall = rec.get("log_time") == "wall_time_ns"
    base = time_base_ns(log.metadata)
    lines = [f"file: {log.path} ({log.size:,} bytes, written by {log.library or 'unknown'})"]
    if log.finished:
        lines.append(("finished: yes (summary and footer present, every CRC checked)"
                      if log.summary else
                      "finished: yes, but it has no summary section (no index and no message "
                      "count to check against: every chunk's CRC checked)")
                     + ("" if end else "; no end-of-recording metadata (recovered copy?)"))
    elif log.damage:
        lines.append(f"finished: NO, DAMAGED: {len(log.damage)} damaged part(s), "
                     f"{log.lost_messages:,} messages known lost, {log.message_count:,} intact "
                     f"(salvage them with `swarm log recover`)")
        lines += ["  " + d.describe() for d in log.damage]
    else:
        lines.append(f"finished: NO ({log.truncated}); readable: {log.readable_bytes:,} of "
                     f"{log.size:,} bytes, {log.message_count:,} messages "
                     f"(finish it with `swarm log recover`)")
    if rec:
        lines.append(f"run id: {rec.get('run_id', '?')}, mode: {rec.get('mode', '?')}, "
                     f"log time: {rec.get('log_time_description', rec.get('log_time', '?'))}, "
                     f"software: swarm {rec.get('software_version', '?')}")
        if "units_3d" in rec:
            lines.append(f"units: {rec['units_3d']}; {rec.get('units_raw', '')}")
    if log.first_time is not None and log.last_time is not None:
        lines.append(f"time: {_seconds(log.first_time, wall, base)} to "
                     f"{_seconds(log.last_time, wall, base)}; duration "
                     f"{(log.last_time - log.first_time) / 1e9:.3f} s")
    timing = log.metadata.get(TIMING)
    if timing:
        lines += format_timing(timing)
    if end:
        lines.append(f"recorder counts: {end.get('samples', '?')} wire messages, "
                     f"{end.get('malformed', '?')} malformed, {end.get('unknown_key', '?')} on "
                     f"unknown keys, {end.get('late', '?')} late; stopped by "
                     f"{end.get('stopped_by', '?')}")
        lines += _refused(end.get("refused", ""))
    schemas = log.topic_schema()
    lines.append(f"channels: {len(schemas)}, messages: {log.message_count:,}")
    width = max((len(t) for t in schemas), default=0)
    for topic in sorted(schemas, key=lambda t: (not is_wire(t), _natural(t))):
        lines.append(f"  {topic:<{width}}  {log.counts.get(topic, 0):>8,}  "
                     f"{schemas[topic] or '(no schema)'}")
    try:
        cfg = config_of(log)
    except LogError as err:
        lines.append(f"config: {err}")
        lines += foxglove_hint(log.path)
        return "\n".join(lines)
    obstacles = f"{len(cfg.obstacles)} obstacles, " if cfg.obstacles else ""
    lines.append(f"config: {len(cfg.robots)} robots, {len(cfg.leaders)} virtual leaders, "
                 f"{obstacles}dt = {cfg.run.dt:g} s, duration {cfg.run.duration:g} s, "
                 f"{cfg.run.mode.value}; r_d = {cfg.potential.r_d:g}, R_s = "
                 f"{cfg.potential.R_s:g}, c = {cfg.potential.c:g}"
                 + ("" if show_config else " (--config prints the TOML)"))
    if set_ := overrides_in(log):
        lines.append("  set on the command line (on top of the TOML): "
                     + " ".join(f"--set {o}" for o in set_))
    lines += _plants(cfg)
    lines += _controller(log, cfg)
    if show_config:
        text = log.attachment("config.toml") or b""
        lines += ["  " + ln for ln in text.decode("utf-8", "replace").splitlines()]
    lines += foxglove_hint(log.path, cfg)
    try:
        traj = trajectory_of(log, cfg)
    except LogError as err:
        lines.append(f"summary: {err}")
        return "\n".join(lines)
    lines += _incidents(log)
    lines += _ros2_robots(log)
    lines += _fault_effects(log, cfg)
    sensed = sensed_errors(logged_messages(log)) if cfg.realism.senses else None
    if sensed is not None:
        lines += format_sensed(sensed, cfg.run.dt, cfg.run.length_unit)
    lines.append("summary:")
    lines += ["  " + ln for ln in format_summary(summarize(traj)).splitlines()]
    return "\n".join(lines)


def _controller(log: LogReadout, cfg: Config) -> list[str]:
    """A user controller's name, source and params, and its faults per robot (the first
    said of each; one event per run of faults)."""
    if cfg.controller is None:
        return []
    meta = controller_in(log.metadata)
    lines = [f"controller: {cfg.controller.function} ({meta.get('path', '?')}, SHA-256 "
             f"{meta.get('sha256', '?')[:16]}...), params {meta.get('params', '{}')}"]
    events, _ = _events(log, (EventKind.CONTROLLER_FAULT,))
    first: dict[int, Event] = {}
    counts: dict[int, int] = {}
    for e in events:
        first.setdefault(e.id, e)
        counts[e.id] = counts.get(e.id, 0) + 1
    lines += [f"  robot {i}: {counts[i]} runs of faulty calls, the first at t = {e.t:.3f} s: "
              f"{e.detail}" for i, e in sorted(first.items())]
    return lines


def _plants(cfg: Config) -> list[str]:
    """With real robots: which robots were real and which virtual."""
    real, virtual = cfg.robot_ids_on(PlantKind.ROS2), cfg.robot_ids_on(PlantKind.SIM)
    if not real:
        return []
    return [f"robots: {len(real)} real (ros2): {', '.join(map(str, real))}"
            + (f"; {len(virtual)} virtual (sim): {', '.join(map(str, virtual))}" if virtual
               else "")]


_INCIDENTS = (EventKind.FAULT, EventKind.ROBOT_LOST, EventKind.ROBOT_REJOINED,
              EventKind.UNRESPONSIVE, EventKind.RESPONSIVE, EventKind.STALE_POSE,
              EventKind.POSE_RETURNED)
_BACK = {EventKind.ROBOT_REJOINED: EventKind.ROBOT_LOST, EventKind.RESPONSIVE:
         EventKind.UNRESPONSIVE, EventKind.POSE_RETURNED: EventKind.STALE_POSE}
"""Each incident that ends one, and the incident it ends."""
_EFFECTS = (EventKind.STALE_COMMAND, EventKind.MISSED_DEADLINE, EventKind.ROBOT_LOST,
            EventKind.UNRESPONSIVE, EventKind.COLLISION, EventKind.PEER_LEAVE)
"""What a fault can do to the run, as the world and the agents log it."""
_ROS2 = (EventKind.PLANT, EventKind.ROS2_GRAPH, EventKind.FOREIGN_DRIVER, EventKind.DRIVEN)
"""A ROS 2 run's account of its robots (:func:`_ros2_robots`)."""
_INCIDENT_TOPICS = frozenset(f"/events/{k.value}" for k in (*_INCIDENTS, *_EFFECTS, *_ROS2,
                                                             EventKind.CONTROLLER_FAULT))


def _events(log: LogReadout, kinds: tuple[EventKind, ...]) -> tuple[list[Event], int]:
    """The logged events of these kinds in sim-time order, and how many did not decode."""
    topics = {f"/events/{k.value}" for k in kinds}
    events: list[Event] = []
    unread = 0
    for m in log.messages:
        if m.topic in topics:
            try:
                events.append(decode(Event, m.data, m.topic))
            except MessageError:
                unread += 1
    return sorted(events, key=lambda e: e.t), unread


def _fault_effects(log: LogReadout, cfg: Config) -> list[str]:
    """Each configured fault beside what followed it: the stops for stale commands, missed
    deadlines, losses, collisions and neighbours lost, logged from its start until a command
    timeout (realtime) or a tick (lockstep) after its end, by kind and the robots involved."""
    if not cfg.faults:
        return []
    events, _ = _events(log, _EFFECTS)
    settle = cfg.realtime.cmd_timeout if cfg.run.mode is Mode.REALTIME else cfg.run.dt
    lines = ["fault effects:"]
    for k, f in enumerate(cfg.faults):
        until = f.until + settle
        hit = [e for e in events if f.at <= e.t <= until]
        span = f"t = {f.at:g} to {f.until:g} s" if f.duration else f"t = {f.at:g} s"
        head = f"  faults[{k}] {f.kind.value} {f.target or ''} ({span}): ".replace("  (", " (")
        if not hit:
            lines.append(head + "no stops, misses, losses, collisions or neighbours lost logged")
            continue
        by_kind: dict[EventKind, set[int]] = {}
        counts: dict[EventKind, int] = {}
        for e in hit:
            counts[e.kind] = counts.get(e.kind, 0) + 1
            robots = {e.peer} if e.role == "world" else {e.id, e.peer} - {NO_PEER}
            by_kind.setdefault(e.kind, set()).update(robots)
        lines.append(head + ", ".join(
            f"{n} {kind.value} (robot{'s' if len(by_kind[kind]) > 1 else ''} "
            f"{', '.join(map(str, sorted(by_kind[kind])))})"
            for kind, n in sorted(counts.items(), key=lambda kv: -kv[1])))
    return lines


def _ros2_robots(log: LogReadout) -> list[str]:
    """A ROS 2 run's robots: what each was driven through, its graph's comings and goings,
    the other nodes that drove it, and for how long the world drove it (the world's
    ``plant``, ``ros2_graph``, ``foreign_driver`` and ``driven`` events)."""
    events, _ = _events(log, _ROS2)
    if not events:
        return []
    lines = ["ROS 2 robots:"]
    for e in sorted(events, key=lambda e: (e.kind is EventKind.DRIVEN, e.t)):
        timed = e.kind in (EventKind.ROS2_GRAPH, EventKind.FOREIGN_DRIVER)
        at = f"t = {e.t:.2f} s " if timed else ""
        lines.append(f"  {at}robot {e.peer}: {e.detail}")
    return lines


def _incidents(log: LogReadout) -> list[str]:
    """Faults injected, robots lost and back (with how long they were gone), in sim time.
    An event that is not an Event now (a log of an older schema) is counted, not read."""
    events, unread = _events(log, _INCIDENTS)
    if not events and not unread:
        return []
    lines = [f"faults, losses and rejoins: {len(events)}"
             + (f" (and {unread} not readable as this version's Event)" if unread else "")]
    gone: dict[tuple[EventKind, int], float] = {}
    for e in events:
        head = f"  t = {e.t:8.3f} s  {e.role} {e.id}: "
        if e.kind is EventKind.FAULT:
            lines.append(head + e.detail)
            continue
        line = head + f"{e.kind.value} robot {e.peer}"
        if e.kind not in _BACK:
            gone[e.kind, e.peer] = e.t
        elif (since := gone.pop((_BACK[e.kind], e.peer), None)) is not None:
            line += f", back after {e.t - since:.3f} s"
        lines.append(line)
    return lines


def recover(src: str | Path, dst: str | Path) -> LogReadout:
    """Copy every intact record of ``src`` (an unfinished or damaged log) into a finished
    ``dst``: the records around a damaged chunk or a message on an unknown channel are kept,
    a repeated chunk's messages once; what was dropped is in the returned readout's
    ``damage`` and in ``dst``'s ``swarm.recovery`` metadata. ``dst`` is checked as ``swarm
    sim -o`` checks its output (not the input, its directory exists), must not exist yet
    (nothing is replaced), and is written whole or not at all."""
    out = Path(dst)
    if (problem := output_problem(out, {"input": src})) is not None:
        raise LogError(problem)
    if out.exists() or out.is_symlink():
        raise LogError(f"{out}: exists; recover writes a new file (give another name)")
    log = read_log(src)
    writer = LogWriter(out, whole=True)
    try:
        for name, data in log.metadata.items():
            writer.metadata(name, data)
        for att in log.attachments:
            writer.attachment(att.name, att.media_type, att.data, att.log_time)
        recovery: RecoveryRecord = {
            "source": str(log.path),
            "source_bytes": str(log.size),
            "readable_bytes": str(log.readable_bytes),
            "source_finished": str(log.finished).lower(),
            "stopped_reading": log.truncated or "",
            "messages": str(len(log.messages)),
            "damaged_parts": str(len(log.damage)),
            "messages_lost": str(log.lost_messages),
            "damage": "; ".join(d.describe() for d in log.damage),
        }
        writer.metadata(RECOVERY, recovery)
        schema_data = {s.name: s.data for s in log.schemas.values()}
        # each channel in its own encodings (a ROS 2 plant's kept messages are CDR, ros2msg)
        encodings = {ch.topic: {"encoding": ch.message_encoding, "schema_encoding":
                                log.schemas[ch.schema_id].encoding}
                     for ch in log.channels.values() if ch.schema_id in log.schemas}
        for m in log.messages:
            cid = writer.channel(m.topic, m.schema_name,
                                 schema_data.get(m.schema_name) if m.schema_name else None,
                                 **encodings.get(m.topic, {}))
            writer.write(cid, m.log_time, m.data, m.publish_time)
        writer.finish()
    except BaseException:
        writer.close()
        raise
    return log
