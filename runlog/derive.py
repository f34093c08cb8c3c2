"""Channels the recorder derives from the wire messages of each tick.

Pure: messages in, records out, no I/O and no clock. Per world tick k, once its states are
complete (a state of tick k + 2 or later has arrived, or the recording ends):

- ``/tf`` (foxglove.FrameTransforms): a frame per robot (``robot_<i>``) and virtual leader
  (``leader_<l>``) under ``world``; ``/robots/<i>/pose``, ``/leaders/<l>/pose``
  (foxglove.PoseInFrame), for the 3D panel's pose arrows;
- ``/scene/links`` (foxglove.SceneUpdate): a line per robot pair closer than R_s, and a line
  from each follower to its leader (E_p); with ``[[obstacles]]``, their outlines (the entity
  ``obstacles``, at the first tick and once a simulated second after);
- ``/plot/distances``: ``d_<a>_<b>`` for every pair closer than R_s, with r_d and the
  residual band r_d ± band; ``/plot/tracking``: ``e_<l>`` = |E_p| of leader l (eq. (16)) and,
  for two leaders, the formation orientation error; ``/plot/potential``: V of eq. (3), in
  floats from the pair distances (the array form's value but for the last bits).

Units: the 3D channels (:data:`METRIC_TOPICS`: ``/tf``, the poses, ``/scene/links``) are in
metres, as Foxglove reads them, converted from the config's ``run.length_unit``
(:func:`metres_per_unit`); the plot channels, like the wire, stay in the config's unit, so
they read as the paper's figures. Log time: in lockstep ``time_base_ns`` + the tick's sim
time (the recording says which base); in realtime the wall clock at receipt.

At once, per WheelCommand: ``/topology/neighbours`` (N_i at tick k) and, where N_i differs
from the previous tick's, ``/topology/changes`` (peer_join / peer_leave Events); with
``[safety]``, per command the filter changed, ``/safety/interventions`` (its nominal and
filtered (u, ω)). Every Event a role publishes is also copied to ``/events/<kind>``.

Which leader reference goes with tick k: in lockstep the LeaderRef of tick k; in realtime,
where the leader keeps its own ticks, the latest one received.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import msgspec

from swarm.analysis.potential import potential_of_distances
from swarm.analysis.timing import Timing
from swarm.config.model import Config, Mode, metres_per_unit
from swarm.config.obstacles import outline
from swarm.wire.codec import encode, model_schema_bytes, schema_bytes, schema_name
from swarm.wire.messages import Event, EventKind, LeaderRef, Message, RobotState, WheelCommand

from . import foxglove as fg
from .topics import SAFETY_TOPIC, TIMING_TOPIC, CommandTiming, NeighbourSet, SafetyIntervention

__all__ = ["METRIC_TOPICS", "Deriver", "Record", "metres_per_unit", "plot_schema",
           "plot_schemas"]

METRIC_TOPICS = ("/tf", "/robots/<i>/pose", "/leaders/<l>/pose", "/scene/links")
"""The channels written in metres (every other channel is in the config's length unit)."""

TICK_LAG = 2
"""Tick k is complete once a state of tick k + TICK_LAG arrives: the lockstep world cannot be two
ticks ahead of any message of tick k (it waits for every cmd(k), and cmd(k) needs ref(k))."""

_LINK_COLOR = (0.2, 0.6, 1.0, 0.8)
_TRACK_COLOR = (1.0, 0.5, 0.1, 0.9)
_OBSTACLE_COLOR = (0.85, 0.2, 0.2, 1.0)


class Record(NamedTuple):
    """One message to write: topic, schema (name, bytes), log time (ns), JSON payload."""

    topic: str
    schema_name: str
    schema: bytes
    log_time: int
    data: bytes


def plot_schema(title: str, fields: dict[str, str], required: list[str]) -> dict[str, Any]:
    """A JSON schema for a Plot-panel channel: numeric fields (name → description), each
    listed, since Foxglove's reader knows only listed properties."""
    return {
        "title": title,
        "type": "object",
        "properties": {name: {"type": "number", "description": desc}
                       for name, desc in fields.items()},
        "required": required,
        "additionalProperties": False,
    }


def plot_schemas(cfg: Config) -> dict[str, dict[str, Any]]:
    """The plot channels' schemas for ``cfg``: a ``d_<a>_<b>`` field for every robot pair
    (present while the pair is within R_s), an ``e_<l>`` for every virtual leader."""
    unit = cfg.run.length_unit
    ids = sorted(cfg.robot_ids)
    dist = {"t": "sim time (s)", "r_d": f"desired distance ({unit})",
            "band_low": f"r_d - band ({unit})", "band_high": f"r_d + band ({unit})",
            "c": f"barrier distance ({unit})"}
    required = list(dist)
    dist.update({f"d_{a}_{b}": f"distance of robots {a} and {b} while within R_s ({unit})"
                 for k, a in enumerate(ids) for b in ids[k + 1:]})
    track = {"t": "sim time (s)"}
    track.update({f"e_{lid}": f"|E_p| of virtual leader {lid} and its follower ({unit})"
                  for lid in sorted(ld.id for ld in cfg.leaders)})
    track["orientation_error_deg"] = (
        "angle between the first two followers' baseline and their leaders' (deg)")
    return {
        "swarm.plot.Distances": plot_schema("swarm.plot.Distances", dist, required),
        "swarm.plot.Tracking": plot_schema("swarm.plot.Tracking", track, ["t"]),
        "swarm.plot.Potential": plot_schema(
            "swarm.plot.Potential",
            {"t": "sim time (s)", "V": "formation potential, eq. (3)"}, ["t", "V"]),
    }


@dataclass
class _Tick:
    t: float
    wall: int
    states: dict[int, RobotState] = field(default_factory=dict)
    refs: dict[int, LeaderRef] = field(default_factory=dict)


class Deriver:
    """Derives Foxglove, plot and topology records from the wire messages, tick by tick."""

    def __init__(self, cfg: Config, *, time_base_ns: int = 0) -> None:
        self.cfg = cfg
        self.lockstep = cfg.run.mode == Mode.LOCKSTEP
        self.time_base_ns = time_base_ns
        """Lockstep: log time = time_base_ns + sim time (ns)."""
        scale = metres_per_unit(cfg.run.length_unit)
        self.metric = scale is not None
        """Whether the 3D channels are converted to metres (the length unit is known)."""
        self.scale = scale if scale is not None else 1.0
        """Metres per config length unit, applied to the 3D channels."""
        self._schemas: dict[str, bytes] = dict(fg.SCHEMA_DATA)
        self._schemas.update({n: schema_bytes(s) for n, s in plot_schemas(cfg).items()})
        self._pending: dict[int, _Tick] = {}
        self._done = -1
        self._latest_ref: dict[int, LeaderRef] = {}
        self._neighbours: dict[int, tuple[int, ...]] = {}
        self.timing = None if self.lockstep else Timing(cfg)
        """Realtime: each command's latency from its state (:mod:`swarm.analysis.timing`)."""
        self._state_seen: dict[tuple[int, int], tuple[int, int | None]] = {}
        """(robot, tick) -> the state's arrival and router stamp, until its command comes."""
        self.late = 0
        """Messages of a tick already derived (still written raw, not derived again)."""
        self._obstacles_due = 0.0
        """Sim time at or after which the obstacles' outlines are drawn again."""

    # -- input ------------------------------------------------------------------------------

    def feed(self, msg: Message, log_time: int, wall: int, stamp: int | None = None
             ) -> list[Record]:
        """Records derived because ``msg`` arrived (log time as the raw message's) at
        ``wall``; ``stamp``: when the run's router took it in, if it says (the clock the
        commands' timing is on where both the state and the command have one)."""
        out: list[Record] = []
        if isinstance(msg, RobotState):
            if self.timing is not None:
                self._state_seen[(msg.id, msg.tick)] = (wall, stamp)
            out += self._complete(msg.tick - TICK_LAG)
            tick = self._tick(msg.tick, msg.t, wall)
            if tick is not None:
                tick.states[msg.id] = msg
                tick.wall = max(tick.wall, wall)
        elif isinstance(msg, LeaderRef):
            self._latest_ref[msg.id] = msg
            if self.lockstep:
                tick = self._tick(msg.tick, msg.t, wall)
                if tick is not None:
                    tick.refs[msg.id] = msg
        elif isinstance(msg, WheelCommand):
            out += self._topology(msg, log_time)
            if msg.intervened:
                out.append(self._record(SAFETY_TOPIC, SafetyIntervention(
                    id=msg.id, tick=msg.tick, t=msg.t, nominal_u=msg.nominal_u,
                    nominal_omega=msg.nominal_omega, u=msg.u, omega=msg.omega,
                    stopped=msg.stopped), log_time))
            if self.timing is not None:
                out.append(self._command_timing(msg, log_time, wall, stamp))
        elif isinstance(msg, Event):
            out.append(self._record(f"/events/{msg.kind.value}", msg, log_time))
        return out

    def finish(self) -> list[Record]:
        """Derive every tick still pending (the recording is ending)."""
        return self._complete(max(self._pending, default=-1))

    # -- ticks ------------------------------------------------------------------------------

    def _tick(self, k: int, t: float, wall: int) -> _Tick | None:
        if k <= self._done:
            self.late += 1
            return None
        tick = self._pending.get(k)
        if tick is None:
            tick = self._pending[k] = _Tick(t, wall)
        return tick

    def _complete(self, upto: int) -> list[Record]:
        out: list[Record] = []
        for k in sorted(k for k in self._pending if k <= upto):
            tick = self._pending.pop(k)
            if tick.states:
                out += self._derive(tick)
            self._done = max(self._done, k)
        return out

    def _log_time(self, tick: _Tick) -> int:
        return self.time_base_ns + round(tick.t * 1e9) if self.lockstep else tick.wall

    def _derive(self, tick: _Tick) -> list[Record]:
        ns = self._log_time(tick)
        ids = sorted(tick.states)
        states = [tick.states[i] for i in ids]
        refs = tick.refs if self.lockstep else dict(self._latest_ref)
        lids = sorted(refs)
        out: list[Record] = []

        m = self.scale
        frames = [(fg.robot_frame(s.id), s.x * m, s.y * m, s.theta) for s in states]
        frames += [(fg.leader_frame(r.id), r.x * m, r.y * m, r.theta)
                   for r in (refs[l] for l in lids)]
        out.append(self._json("/tf", fg.FRAME_TRANSFORMS, ns, fg.frame_transforms(ns, frames)))
        for s in states:
            out.append(self._json(f"/robots/{s.id}/pose", fg.POSE_IN_FRAME, ns,
                                  fg.pose_in_frame(ns, s.x * m, s.y * m, s.theta)))
        for lid in lids:
            r = refs[lid]
            out.append(self._json(f"/leaders/{lid}/pose", fg.POSE_IN_FRAME, ns,
                                  fg.pose_in_frame(ns, r.x * m, r.y * m, r.theta)))

        pot = self.cfg.potential
        links: list[tuple[tuple[float, float], tuple[float, float]]] = []
        dist: dict[str, float] = {"t": tick.t, "r_d": pot.r_d,
                                  "band_low": pot.r_d - pot.band_halfwidth,
                                  "band_high": pot.r_d + pot.band_halfwidth, "c": pot.c}
        pair_ds: list[float] = []  # every pair's distance, for V of eq. (3)
        for a, sa in enumerate(states):
            for b in range(a + 1, len(states)):
                sb = states[b]
                d = math.dist((sa.x, sa.y), (sb.x, sb.y))
                pair_ds.append(d)
                if d < pot.R_s:
                    links.append(((sa.x * m, sa.y * m), (sb.x * m, sb.y * m)))
                    dist[f"d_{ids[a]}_{ids[b]}"] = d
        track: dict[str, float] = {"t": tick.t}
        tracks: list[tuple[tuple[float, float], tuple[float, float]]] = []
        for lid in lids:
            f = tick.states.get(refs[lid].follower)
            if f is not None:
                r = refs[lid]
                track[f"e_{lid}"] = math.hypot(r.x - f.x, r.y - f.y)
                tracks.append(((f.x * m, f.y * m), (r.x * m, r.y * m)))
        orientation = self._orientation_error(tick, refs, lids)
        if orientation is not None:
            track["orientation_error_deg"] = math.degrees(orientation)

        out.append(self._json("/scene/links", fg.SCENE_UPDATE, ns, fg.scene_update([
            fg.line_entity(ns, "neighbour_links", links, _LINK_COLOR, 2.0,
                           {"R_s": f"{pot.R_s:g} {self.cfg.run.length_unit}"}),
            fg.line_entity(ns, "tracking_errors", tracks, _TRACK_COLOR, 1.0),
            *self._obstacles(ns, tick.t),
        ])))
        out.append(self._json("/plot/distances", "swarm.plot.Distances", ns, dist))
        if len(track) > 1:
            out.append(self._json("/plot/tracking", "swarm.plot.Tracking", ns, track))
        v = potential_of_distances(pair_ds, pot)
        if math.isfinite(v):
            out.append(self._json("/plot/potential", "swarm.plot.Potential", ns,
                                  {"t": tick.t, "V": v}))
        return out

    def _obstacles(self, ns: int, t: float) -> list[dict[str, Any]]:
        """The obstacles' outlines (in metres), when due: they never move, so once a second
        keeps them drawn wherever a viewer seeks to without a copy in every tick."""
        if not self.cfg.obstacles or t < self._obstacles_due:
            return []
        self._obstacles_due = math.floor(t) + 1.0
        m = self.scale
        edges = [((ax * m, ay * m), (bx * m, by * m)) for ob in self.cfg.obstacles
                 for (ax, ay), (bx, by) in itertools.pairwise(outline(ob))]
        return [fg.line_entity(ns, "obstacles", edges, _OBSTACLE_COLOR, 3.0,
                               {"obstacles": str(len(self.cfg.obstacles))})]

    def _orientation_error(self, tick: _Tick, refs: dict[int, LeaderRef],
                           lids: list[int]) -> float | None:
        """Angle between the first two followers' baseline and their leaders' (rad, |.|)."""
        if len(lids) < 2:
            return None
        r0, r1 = refs[lids[0]], refs[lids[1]]
        f0, f1 = tick.states.get(r0.follower), tick.states.get(r1.follower)
        if f0 is None or f1 is None:
            return None
        err = (math.atan2(f1.y - f0.y, f1.x - f0.x) - math.atan2(r1.y - r0.y, r1.x - r0.x))
        return abs(math.remainder(err, math.tau))

    # -- topology ---------------------------------------------------------------------------

    def _topology(self, cmd: WheelCommand, log_time: int) -> list[Record]:
        now = tuple(sorted(cmd.neighbours))
        before = self._neighbours.get(cmd.id, ())  # the first set: every neighbour joins
        self._neighbours[cmd.id] = now
        out = [self._record("/topology/neighbours", NeighbourSet(
            id=cmd.id, tick=cmd.tick, t=cmd.t, neighbours=list(now), count=len(now),
        ), log_time)]
        changes = [(EventKind.PEER_JOIN, p) for p in sorted(set(now) - set(before))]
        changes += [(EventKind.PEER_LEAVE, p) for p in sorted(set(before) - set(now))]
        for kind, peer in changes:
            ev = Event(role="agent", id=cmd.id, tick=cmd.tick, t=cmd.t, kind=kind, peer=peer,
                       detail="derived by the recorder from consecutive WheelCommand.neighbours")
            out.append(self._record("/topology/changes", ev, log_time))
        return out

    def _command_timing(self, cmd: WheelCommand, log_time: int, wall: int,
                        stamp: int | None) -> Record:
        """The command's latency from its state: router stamp to router stamp where both
        have one, else arrival to arrival (never one clock less the other)."""
        assert self.timing is not None
        seen = self._state_seen.pop((cmd.id, cmd.tick), None)
        if len(self._state_seen) > 4096:  # states no command answered (the robot skipped them)
            oldest = cmd.tick - 8 * self.timing.period_ticks
            self._state_seen = {k: v for k, v in self._state_seen.items() if k[1] >= oldest}
        cmd_at, state_at = wall, None if seen is None else seen[0]
        if seen is not None and seen[1] is not None and stamp is not None:
            cmd_at, state_at = stamp, seen[1]
        latency, late, stale = self.timing.add(cmd.id, cmd.tick, cmd_at, state_at,
                                               cmd.neighbour_ticks)
        return self._record(TIMING_TOPIC, CommandTiming(
            id=cmd.id, tick=cmd.tick, t=cmd.t, latency_ms=-1.0 if latency is None else latency,
            late=late, stale_peers=stale), log_time)

    # -- records ----------------------------------------------------------------------------

    def _json(self, topic: str, name: str, ns: int, obj: Any) -> Record:
        return Record(topic, name, self._schemas[name], ns, encode(obj))

    def _record(self, topic: str, msg: msgspec.Struct, ns: int) -> Record:
        model = type(msg)
        return Record(topic, schema_name(model), model_schema_bytes(model), ns, encode(msg))
