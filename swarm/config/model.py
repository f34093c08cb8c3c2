"""Run configuration: TOML validated by pydantic models that reject unknown keys.

Units are whatever the config file uses consistently; the paper configs use centimetres and
seconds (k_g multiplies a gradient in 1/cm). Every problem is reported with the dotted path of
the field it concerns, one line each, by :func:`load_config` raising :class:`ConfigError`.
"""

from __future__ import annotations

import copy
import difflib
import itertools
import math
import re
import tomllib
import typing
from collections.abc import Mapping, Sequence
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from swarm.config.overrides import (
    Override,
    OverrideError,
    apply_overrides,
    config_digest,
)
from swarm.config.realism import NET_KINDS, NetKind, RealismConfig, kind_among, realism_problems
from swarm.config.ros2 import PlantConfig, PlantKind, Ros2Config, ros2_problems
from swarm.wire.keys import ROLES, Kind, route_of
from swarm.wire.messages import LIMIT

__all__ = [
    "MAX_CONFIG_BYTES",
    "MAX_ID",
    "MAX_TICKS",
    "Config",
    "ConfigError",
    "Mode",
    "load_config",
    "metres_per_unit",
    "parse_config",
    "read_config",
    "starts_within",
]

_METRES = {"m": 1.0, "metre": 1.0, "meter": 1.0, "metres": 1.0, "meters": 1.0,
           "cm": 0.01, "centimetre": 0.01, "centimeter": 0.01, "centimetres": 0.01,
           "centimeters": 0.01, "mm": 0.001, "millimetre": 0.001, "millimeter": 0.001,
           "millimetres": 0.001, "millimeters": 0.001, "um": 1e-6, "µm": 1e-6, "km": 1000.0,
           "dm": 0.1, "in": 0.0254, "inch": 0.0254, "inches": 0.0254, "ft": 0.3048,
           "foot": 0.3048, "feet": 0.3048}


def metres_per_unit(unit: str) -> float | None:
    """How many metres one ``unit`` is (``cm`` → 0.01); None for a unit it does not know."""
    return _METRES.get(unit.strip().lower())


MAX_TICKS = 10_000_000
"""The most ticks a run may have (run.duration / run.dt): a day at dt = 0.01 s, 1.2 GB of
trajectory for three robots, hours of a lockstep run. A config beyond it is a typo."""
MAX_ID = 2**31 - 1
"""The largest robot or leader id: an int32, so every id fits the wire (msgspec's int64),
the trajectory's arrays and a JSON number in a browser (2^53) with room to spare."""
MAX_CONFIG_BYTES = 16 << 20
"""A config is text of a few kB (100,000 robots from ``swarm gen`` take 7 MB): a larger file
is not one, and is not read further (``swarm check /dev/zero`` stops at once)."""

# Strict: a TOML string ("0.01") or boolean (true) where a number belongs is an error, not
# silently converted; integers are still accepted for floats. Every number stays within
# the wire's range (swarm.wire.messages.LIMIT), so no config value is one a message refuses.
Positive = Annotated[float, Field(gt=0, le=LIMIT, allow_inf_nan=False, strict=True)]
Finite = Annotated[float, Field(ge=-LIMIT, le=LIMIT, allow_inf_nan=False, strict=True)]
Pose = tuple[Finite, Finite, Finite]
Id = Annotated[int, Field(ge=0, le=MAX_ID, strict=True)]

# Two leaders' offset must equal r_d (§6.2); a relative tolerance absorbs decimal rounding.
_OFFSET_RTOL = 1e-6


class ConfigError(Exception):
    """A config that cannot be run; ``problems`` holds one line per problem."""

    def __init__(self, problems: list[str]) -> None:
        super().__init__("\n".join(problems))
        self.problems = problems


class Mode(StrEnum):
    LOCKSTEP = "lockstep"
    REALTIME = "realtime"


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class RunConfig(_Model):
    duration: Positive
    """Simulated time to run, in the config's time unit (s)."""
    dt: Positive
    """Control and integration period (s)."""
    mode: Mode = Mode.LOCKSTEP
    seed: Annotated[int, Field(strict=True)] = 0
    length_unit: str = "cm"
    """The unit every length in the config is in (axis labels; the maths is unit-free)."""


class PotentialConfig(_Model):
    """Eqs. (28)-(29): barrier at c, minimum at r_d, flat from R_s on."""

    r_d: Positive
    R_s: Positive
    c: Positive
    band: Positive | None = None
    """Half-width of the residual band around r_d used by the summary; default r_d / 4."""

    @property
    def band_halfwidth(self) -> float:
        return self.band if self.band is not None else self.r_d / 4


class FormationGains(_Model):
    """Eqs. (5)-(6)."""

    k_g: Positive
    k_a: Positive


class TrackingGains(_Model):
    """Eqs. (17)-(18)."""

    k1: Positive
    k2: Positive
    k3: Positive


class RobotModel(_Model):
    """Eq. (2) and the actuators' limit."""

    wheel_radius: Positive
    axle_length: Positive
    max_wheel_speed: Positive
    """Largest wheel angular speed magnitude (rad/s); each wheel is saturated to it."""

    @property
    def max_speed(self) -> float:
        """Largest linear speed the wheel limit allows (length unit / s)."""
        return self.wheel_radius * self.max_wheel_speed


class RobotConfig(_Model):
    id: Id
    start: Pose
    """Initial (x, y, θ); θ = 0 points along +y (eq. (1))."""
    plant: PlantKind | None = None
    """What the world drives this robot through: ``"sim"`` (a virtual robot, integrated by
    the world) or ``"ros2"`` (a real one, over ROS 2); default ``[plant] kind``."""


class LeaderConfig(_Model):
    id: Id
    start: Pose
    u: Finite
    """u_rlv, linear velocity of the virtual leader."""
    omega: Finite
    """ω_rlv, angular velocity of the virtual leader (rad/s)."""
    follower: Annotated[int, Field(le=MAX_ID, strict=True)]
    """Id of the robot that tracks this virtual leader."""


class LockstepConfig(_Model):
    deadline: Positive = 2.0
    """Wall seconds a participant waits for one tick's messages before counting a miss."""
    max_missed: Annotated[int, Field(ge=1, strict=True)] = 3
    """Consecutive missed deadlines after which the world stops waiting for a robot (it
    stands still) until a command of it arrives again: a hung agent does not stall the run."""


class RealtimeConfig(_Model):
    time_scale: Positive = 1.0
    """Simulated seconds per wall second (> 1 runs faster than the wall clock)."""
    control_rate: Positive = 50.0
    """Agent control loop rate (Hz, in simulated time)."""
    peer_timeout: Positive = 0.5
    """A peer pose older than this (simulated s) is dropped."""
    cmd_timeout: Positive = 0.25
    """The world stops a robot whose latest command is older than this (simulated s)."""
    late_warning: Annotated[float, Field(ge=0, le=1, allow_inf_nan=False, strict=True)] = 0.01
    """``swarm up`` warns when more than this fraction of the commands came later than one
    control period (from their state, on the run's router's stamps:
    :mod:`swarm.analysis.timing`)."""
    priority: Annotated[int, Field(ge=0, le=99, strict=True)] = 10
    """``SCHED_FIFO`` priority (1-99) of the tick path's processes (the world, the agents, the
    leader), so a busy machine's other work does not delay a command; 0: the OS's normal
    scheduling. Where not permitted, they run at normal scheduling (``bus.priority``)."""


class Restart(StrEnum):
    NO = "no"
    ON_FAILURE = "on-failure"


class LaunchConfig(_Model):
    """How ``swarm up`` treats a role process that fails (as ros2 launch's respawn and dora's
    restart policy do). Only agents are restarted: a restarted agent rejoins the run."""

    restart: Restart = Restart.NO
    max_restarts: Annotated[int, Field(ge=0, strict=True)] = 3
    """Restarts per agent at most."""
    backoff: Annotated[float, Field(ge=0, allow_inf_nan=False, strict=True)] = 0.5
    """Wall seconds before a restart."""


class FaultKind(StrEnum):
    KILL = "kill"
    """SIGKILL the target's process (by its launcher)."""
    PAUSE = "pause"
    """SIGSTOP the target's process for ``duration``, then SIGCONT (by its launcher)."""
    DROP = "drop"
    """Drop ``fraction`` of the target's publications of ``keys`` (in its Role seam)."""
    DELAY = "delay"
    """Hold each of the target's publications ``ms`` milliseconds (in its Role seam)."""
    PARTITION = "partition"
    """No message between robots of different ``groups`` (in every agent's Role seam)."""


class FaultConfig(_Model):
    """One fault injected into a run, at a sim time, reproducibly (drops draw from a
    generator seeded by ``run.seed`` and the fault's index)."""

    at: Annotated[float, Field(ge=0, allow_inf_nan=False, strict=True)]
    """Sim seconds."""
    kind: FaultKind
    target: str = ""
    """``ROLE:ID``, e.g. ``agent:3`` (kill, pause, drop, delay)."""
    duration: Annotated[float, Field(gt=0, allow_inf_nan=False, strict=True)] | None = None
    """Sim seconds (pause, drop, delay, partition)."""
    fraction: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False, strict=True)] = 1.0
    """drop: the share of publications dropped."""
    keys: list[Annotated[Kind, kind_among((*NET_KINDS, Kind.EVENT))]] | None = None
    """drop, delay: the kinds of key dropped or held (default: all of them)."""
    ms: Positive | None = None
    """delay: milliseconds."""
    groups: list[list[int]] = []
    """partition: robot ids per side."""

    @property
    def until(self) -> float:
        return self.at + (self.duration or 0.0)

    def member(self) -> tuple[str, int] | None:
        """The target as (role, id), None if it is not of that form."""
        role, _, rid = self.target.partition(":")
        return (role, int(rid)) if role and rid.isdigit() else None


class Config(_Model):
    run: RunConfig
    potential: PotentialConfig
    formation: FormationGains
    tracking: TrackingGains
    robot: RobotModel
    robots: Annotated[list[RobotConfig], Field(min_length=1)]
    leaders: list[LeaderConfig] = []
    lockstep: LockstepConfig = LockstepConfig()
    realtime: RealtimeConfig = RealtimeConfig()
    launch: LaunchConfig = LaunchConfig()
    faults: list[FaultConfig] = []
    zenoh: dict[str, Any] = {}
    """Passed unchanged to Zenoh (json5 keys), for runs across several hosts."""
    plant: PlantConfig = PlantConfig()
    """What the world drives: the simulated robots, or ROS 2 robots (``[ros2]``)."""
    ros2: Ros2Config = Ros2Config()
    realism: RealismConfig = RealismConfig()
    """Sensing, actuation and network imperfections (:mod:`swarm.realism`); all off."""

    @property
    def robot_ids(self) -> list[int]:
        return sorted(r.id for r in self.robots)

    def updated(self, values: Mapping[str, Any]) -> Config:
        """A copy with fields set by dotted path (``{"potential.c": 30, "robots[0].start":
        [0, 0, 0]}``), validated exactly as a file is (:func:`parse_config`): ConfigError,
        one line per problem, for what the file would be refused for."""
        doc = self.model_dump(mode="json")
        overrides = [Override(path, value) for path, value in values.items()]
        try:
            return parse_config(apply_overrides(doc, overrides))
        except OverrideError as err:
            raise ConfigError([str(err)]) from None

    def model_copy(self, *, update: Mapping[str, Any] | None = None,
                   deep: bool = False) -> Config:
        """pydantic's copy, but ``update`` is validated (:meth:`updated`): pydantic's own
        skips validation, so ``update={"potential": ...}`` with c > r_d would run."""
        if not update:
            return super().model_copy(deep=deep)
        return self.updated({k: _plain(v) for k, v in update.items()})

    def robot_ids_on(self, kind: PlantKind) -> list[int]:
        """The robots driven through ``kind`` (their own ``plant``, else ``[plant] kind``),
        in id order."""
        return sorted(r.id for r in self.robots if (r.plant or self.plant.kind) is kind)

    @property
    def steps(self) -> int:
        return round(self.run.duration / self.run.dt)

    def leader_of(self, robot_id: int) -> LeaderConfig | None:
        return next((lv for lv in self.leaders if lv.follower == robot_id), None)

    def seam_faults(self) -> list[FaultConfig]:
        """``faults``, then the realism's network terms as whole-run faults of the roles
        that publish each kind: a ``drop`` per lossy kind, a ``delay`` per delayed one, from
        t = 0 to the run's end (which a fault lasting to it includes: :mod:`bus.faults`)."""
        r, whole = self.realism, self.run.duration
        out = list(self.faults)
        for kind, fraction in sorted(r.loss.items()):
            if fraction > 0:
                out += [FaultConfig(at=0.0, duration=whole, kind=FaultKind.DROP, target=m,
                                    fraction=fraction, keys=[kind])
                        for m in self._publishers(kind)]
        for kind, ms in sorted(r.delay_ms.items()):
            out += [FaultConfig(at=0.0, duration=whole, kind=FaultKind.DELAY, target=m, ms=ms,
                                keys=[kind]) for m in self._publishers(kind)]
        return out

    def _publishers(self, kind: NetKind) -> list[str]:
        """The role instances (``ROLE:ID``) that publish messages of ``kind``
        (:data:`swarm.wire.keys.ROUTES`): every agent, or the one instance of its role."""
        role = route_of(kind).by
        return [f"{role}:{i}" for i in (self.robot_ids if role == "agent" else [0])]


def _plain(value: Any) -> Any:
    """A model (or a list of them) as the TOML document's tables, for :func:`parse_config`."""
    if isinstance(value, BaseModel):
        return value.model_dump(mode="json")
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def _physics_problems(cfg: Config) -> list[str]:
    """Checks no single field can make: the relations §6 and Definition 1 require."""
    problems: list[str] = []
    if metres_per_unit(cfg.run.length_unit) is None:
        problems.append(f"run.length_unit: {cfg.run.length_unit!r} is not a length unit the "
                        "log can put Foxglove's 3D channels in metres from (one of m, cm, mm, "
                        "um, dm, km, in, ft, or their names)")
    if cfg.run.dt > cfg.run.duration:
        problems.append(f"run.dt: {cfg.run.dt:g} is longer than run.duration "
                        f"({cfg.run.duration:g}): the run would have no tick")
    ticks = cfg.run.duration / cfg.run.dt
    if ticks > MAX_TICKS:
        problems.append(f"run.duration / run.dt: {cfg.run.duration:g} / {cfg.run.dt:g} = "
                        f"{ticks:.3g} ticks, more than a run may have ({MAX_TICKS:,})")
    else:
        problems += _reach_problems(cfg)
    pot = cfg.potential
    if not pot.c < pot.r_d:
        problems.append(f"potential.c: must be < r_d (c = {pot.c}, r_d = {pot.r_d})")
    if not pot.r_d < pot.R_s:
        problems.append(f"potential.r_d: must be < R_s (r_d = {pot.r_d}, R_s = {pot.R_s})")

    ids = [r.id for r in cfg.robots]
    for rid in sorted({i for i in ids if ids.count(i) > 1}):
        problems.append(f"robots: id {rid} is used {ids.count(rid)} times")
    lids = [lv.id for lv in cfg.leaders]
    for lid in sorted({i for i in lids if lids.count(i) > 1}):
        problems.append(f"leaders: id {lid} is used {lids.count(lid)} times")

    followers: dict[int, int] = {}
    for k, lv in enumerate(cfg.leaders):
        if lv.follower not in ids:
            problems.append(f"leaders[{k}].follower: robot {lv.follower} does not exist")
        elif lv.follower in followers:
            problems.append(
                f"leaders[{k}].follower: robot {lv.follower} already follows leader "
                f"{followers[lv.follower]}"
            )
        else:
            followers[lv.follower] = lv.id

    problems += _fault_problems(cfg)
    problems += realism_problems(cfg.realism, lockstep=cfg.run.mode is Mode.LOCKSTEP,
                                 sim_plant=bool(cfg.robot_ids_on(PlantKind.SIM)), dt=cfg.run.dt,
                                 duration=cfg.run.duration)
    real = cfg.robot_ids_on(PlantKind.ROS2)
    source = "plant.kind" if cfg.plant.kind is PlantKind.ROS2 else next(
        (f"robots[{k}].plant" for k, rc in enumerate(cfg.robots) if rc.plant is PlantKind.ROS2),
        "")
    problems += ros2_problems(cfg.ros2, source=source, realtime=cfg.run.mode is Mode.REALTIME,
                              time_scale=cfg.realtime.time_scale, robot_ids=real)
    if not pot.c < pot.r_d:
        return problems  # the distance checks below need a valid barrier
    for a, b, d in starts_within([r.start[:2] for r in cfg.robots], pot.c):
        problems.append(
            f"robots[{a}].start, robots[{b}].start: robots {ids[a]} and {ids[b]} start "
            f"{d:g} apart, not farther than c = {pot.c:g} (infinite barrier)"
        )

    for (ka, la), (kb, lb) in itertools.combinations(enumerate(cfg.leaders), 2):
        if (la.u, la.omega) != (lb.u, lb.omega):
            problems.append(
                f"leaders[{kb}]: (u, omega) = ({lb.u:g}, {lb.omega:g}) differs from "
                f"leaders[{ka}] ({la.u:g}, {la.omega:g}); §6.2 needs equal velocities"
            )
        off = math.dist(la.start[:2], lb.start[:2])
        if not math.isclose(off, pot.r_d, rel_tol=_OFFSET_RTOL):
            problems.append(
                f"leaders[{ka}].start, leaders[{kb}].start: leaders {la.id} and {lb.id} "
                f"are {off:g} apart; §6.2 needs ||r_lvij|| = r_d = {pot.r_d:g}"
            )
    return problems


def _reach_problems(cfg: Config) -> list[str]:
    """Every robot and leader stays within the wire's range (±LIMIT) for the whole run, at
    its top speed: a pose the wire refuses would silently take the robot out of the run."""
    problems = []
    movers = [(f"robots[{k}]", r.start, cfg.robot.max_speed) for k, r in enumerate(cfg.robots)]
    movers += [(f"leaders[{k}]", lv.start, abs(lv.u)) for k, lv in enumerate(cfg.leaders)]
    for where, (x, y, _), speed in movers:
        reach = max(abs(x), abs(y)) + speed * cfg.run.duration
        if reach > LIMIT:
            problems.append(
                f"{where}.start: starting at ({x:g}, {y:g}) at up to {speed:g} per s for "
                f"{cfg.run.duration:g} s, it can reach {reach:.3g}, beyond ±{LIMIT:g}, the "
                "wire's range")
    return problems


def starts_within(xy: Sequence[Sequence[float]], c: float) -> list[tuple[int, int, float]]:
    """(a, b, d) for the points a < b (list indices) d <= c apart, in order of (a, b).

    d is sqrt(dx*dx + dy*dy), the control law's distance. The robots are binned in square
    cells of side 2c (wider if the coordinates are over 2^30 cells across, so every cell
    index is a finite integer), so a pair that close is in the same or adjacent cells:
    linear in the number of robots, and no numpy (every role validates its config; an agent
    has no other use for it)."""
    extent = max((abs(v) for p in xy for v in p[:2]), default=0.0)
    side = max(2 * c, extent * 2.0**-30)
    cells: dict[tuple[int, int], list[int]] = {}
    for a, (x, y) in enumerate(xy):
        cells.setdefault((math.floor(x / side), math.floor(y / side)), []).append(a)
    close = []
    for (cx, cy), members in cells.items():
        near = [b for dx, dy in itertools.product((-1, 0, 1), repeat=2)
                for b in cells.get((cx + dx, cy + dy), ())]
        for a in members:
            xa, ya = xy[a]
            for b in near:
                if b > a:
                    dx, dy = xa - xy[b][0], ya - xy[b][1]
                    d = math.sqrt(dx * dx + dy * dy)
                    if d <= c:
                        close.append((a, b, d))
    return sorted(close)


def _fault_problems(cfg: Config) -> list[str]:
    """What each fault kind needs, and that its targets are in the run."""
    problems: list[str] = []
    ids = set(cfg.robot_ids)
    for k, f in enumerate(cfg.faults):
        where = f"faults[{k}]"
        needs_target = f.kind is not FaultKind.PARTITION
        if needs_target:
            m = f.member()
            if m is None:
                problems.append(f"{where}.target: {f.target!r} is not ROLE:ID (e.g. agent:3)")
            elif m[0] == "agent" and m[1] not in ids:
                problems.append(f"{where}.target: robot {m[1]} is not in the config")
            elif m[0] not in ROLES:
                problems.append(f"{where}.target: unknown role {m[0]!r}")
        if f.kind is not FaultKind.KILL and f.duration is None:
            problems.append(f"{where}.duration: a {f.kind.value} fault needs one")
        if f.kind is FaultKind.DELAY and f.ms is None:
            problems.append(f"{where}.ms: a delay fault needs one")
        if f.kind is FaultKind.PARTITION:
            seen = [i for g in f.groups for i in g]
            if len(f.groups) < 2 or len(seen) != len(set(seen)):
                problems.append(f"{where}.groups: needs two or more disjoint groups of robots")
            problems += [f"{where}.groups: robot {i} is not in the config"
                         for i in sorted(set(seen) - ids)]
        if f.at > cfg.run.duration:
            problems.append(f"{where}.at: {f.at:g} is after the run's end ({cfg.run.duration:g})")
    return problems


def _model_in(tp: Any) -> type[BaseModel] | None:
    """The model a field holds, looking inside list[...] and the like."""
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return tp
    for arg in typing.get_args(tp):
        if (m := _model_in(arg)) is not None:
            return m
    return None


def _keys_at(loc: tuple[int | str, ...]) -> list[str]:
    """The keys the table at ``loc`` accepts (empty if ``loc`` is not a table)."""
    model: type[BaseModel] | None = Config
    for part in loc:
        if isinstance(part, int):
            continue
        field = model.model_fields.get(part) if model is not None else None
        model = _model_in(field.annotation) if field is not None else None
    return list(model.model_fields) if model is not None else []


def _describe(err: ValidationError) -> list[str]:
    """One line per problem. A misspelt key is one problem, not an unknown key plus a missing
    one: it is reported once, with the key it most likely means."""
    errors = err.errors()
    missing = {tuple(e["loc"]) for e in errors if e["type"] == "missing"}
    meant: dict[int, str] = {}
    for k, e in enumerate(errors):
        if e["type"] != "extra_forbidden" or not isinstance(e["loc"][-1], str):
            continue
        parent, key = tuple(e["loc"][:-1]), e["loc"][-1]
        gone = [name for name in _keys_at(parent) if (*parent, name) in missing]
        close = (difflib.get_close_matches(key, gone, n=1, cutoff=0.6)
                 or difflib.get_close_matches(key, _keys_at(parent), n=1, cutoff=0.6))
        if close:
            meant[k] = close[0]
            missing.discard((*parent, close[0]))

    lines = []
    for k, e in enumerate(errors):
        loc = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in e["loc"]).lstrip(".")
        if e["type"] == "extra_forbidden":
            hint = f" (did you mean {meant[k]}?)" if k in meant else ""
            lines.append(f"{loc}: unknown key{hint}")
        elif LIMIT in (e.get("ctx") or {}).values():
            lines.append(f"{loc}: {e['input']:g} is beyond ±{LIMIT:g}, the wire's range "
                         "(the largest number a message carries)")
        elif e["type"] == "missing" and tuple(e["loc"]) not in missing:
            continue  # reported as the misspelling above
        else:
            lines.append(f"{loc or '(top level)'}: {e['msg']}")
    return lines


def parse_config(data: dict[str, Any]) -> Config:
    """Validate a parsed TOML document; raise ConfigError listing every problem: those of
    single fields, and the relations between the fields that are valid (a negative k1 does
    not hide c > r_d)."""
    try:
        cfg = Config.model_validate(data)
    except ValidationError as err:
        lines = _describe(err)
        stand_in = _stand_in(data, err)
        if stand_in is not None:
            cfg, replaced = stand_in
            lines += [line for line in _physics_problems(cfg) if not _about(line, replaced)]
        raise ConfigError(lines) from None
    problems = _physics_problems(cfg)
    if problems:
        raise ConfigError(problems)
    return cfg


_STAND_INS: dict[str, Any] = {"missing": 1.0, "tuple_type": [0.0, 0.0, 0.0],
                              "too_short": [0.0, 0.0, 0.0], "too_long": [0.0, 0.0, 0.0],
                              "int_type": 1, "int_parsing": 1, "string_type": "x",
                              "bool_type": False, "list_type": [], "dict_type": {},
                              "model_type": {}}
"""What stands in for a value pydantic refused, by the kind of refusal (else 1.0: most fields
are positive numbers). Only so that the other fields' relations can be checked."""


def _stand_in(data: dict[str, Any], err: ValidationError) -> tuple[Config, list[str]] | None:
    """The document with every refused value replaced by one that passes (an unknown key
    removed), validated, and the replaced fields' dotted paths; None if no such stand-in is
    found in a few rounds (a missing table takes one round per level)."""
    doc = copy.deepcopy(data)
    replaced: list[str] = []
    for _ in range(5):
        for e in err.errors():
            loc, kind = tuple(e["loc"]), e["type"]
            if kind.startswith("enum") and isinstance(e.get("ctx"), dict):
                value: Any = str(e["ctx"].get("expected", "")).split("'")[1:2] or [None]
                value = value[0]
            else:
                value = _STAND_INS.get(kind, 1.0)
            if not _put(doc, loc, None if kind == "extra_forbidden" else value):
                return None
            replaced.append("".join(f"[{p}]" if isinstance(p, int) else f".{p}"
                                    for p in loc).lstrip("."))
        try:
            return Config.model_validate(doc), replaced
        except ValidationError as again:
            err = again
    return None


def _put(doc: Any, loc: tuple[int | str, ...], value: Any) -> bool:
    """Set (``value`` None: delete) ``loc`` in the document; False where it cannot."""
    node = doc
    for part, nxt in itertools.pairwise(loc):
        if isinstance(node, dict):
            node = node.setdefault(part, [] if isinstance(nxt, int) else {})
        elif isinstance(node, list) and isinstance(part, int) and part < len(node):
            node = node[part]
        else:
            return False
    last = loc[-1] if loc else None
    if isinstance(node, dict) and isinstance(last, str):
        if value is None:
            node.pop(last, None)
        else:
            node[last] = value
        return True
    if isinstance(node, list) and isinstance(last, int) and value is not None:
        if last == len(node):  # a missing entry at the end: a list too short
            node.append(value)
        elif last < len(node):
            node[last] = value
        else:
            return False
        return True
    return False


def _about(line: str, paths: Sequence[str]) -> bool:
    """Whether a problem line concerns one of ``paths`` (a stand-in's field): named before
    its colon, or its name in the text."""
    head = line.partition(": ")[0].split(", ")
    for path in paths:
        if any(h == path or h.startswith((path + ".", path + "[")) or
               path.startswith((h + ".", h + "[")) for h in head):
            return True
        leaf = path.rsplit(".", 1)[-1].split("[")[0]
        if re.search(rf"(?<![\w.]){re.escape(leaf)}(?![\w])", line):
            return True
    return False


def _bytes_of(p: Path) -> bytes:
    """The file's bytes, read once, at most :data:`MAX_CONFIG_BYTES`; ConfigError (one
    line) for anything else."""
    try:
        with p.open("rb") as f:
            data = f.read(MAX_CONFIG_BYTES + 1)
    except OSError as err:
        raise ConfigError([f"{p}: cannot read ({err.strerror})"]) from None
    if len(data) > MAX_CONFIG_BYTES:
        raise ConfigError([f"{p}: not a config: more than {MAX_CONFIG_BYTES >> 20} MiB"])
    return data


def _text_of(p: Path, data: bytes) -> str:
    """The config's text: UTF-8, with or without a byte-order mark; ConfigError (one line)
    for anything else."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        utf16 = data[:2] in (b"\xff\xfe", b"\xfe\xff")
        raise ConfigError([f"{p}: not UTF-8 text{' (UTF-16? save it as UTF-8)' if utf16 else ''}"
                           f": byte {data[err.start]:#04x} at offset {err.start}"]) from None


def load_config(path: str | Path) -> Config:
    """Read and validate a TOML config file."""
    return read_config(path)[0]


def read_config(path: str | Path, sha256: str | None = None,
                overrides: Sequence[Override] = ()) -> tuple[Config, bytes]:
    """Read a TOML config file once and validate it, with ``overrides`` set in its document
    first (:mod:`swarm.config.overrides`: validated exactly as the file is): the config and
    the very bytes it was validated from (what ``swarm up`` hands every role, and the log
    records). With ``sha256``, a file and overrides of another digest
    (:func:`~swarm.config.overrides.config_digest`) are refused first, in one line: not the
    config that was checked."""
    p = Path(path)
    data = _bytes_of(p)
    if sha256 is not None and (got := config_digest(data, overrides)) != sha256:
        raise ConfigError([f"{p}: not the config that was checked (its SHA-256 is "
                           f"{got[:16]}..., the checked one's {sha256[:16]}...)"])
    text = _text_of(p, data)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError([f"{p}: invalid TOML: {err}"]) from None
    try:
        return parse_config(apply_overrides(doc, overrides)), data
    except OverrideError as err:
        raise ConfigError([f"--set {err}"]) from None
    except ConfigError as err:
        raise ConfigError([_attributed(line, p, overrides) for line in err.problems]) from None


def _attributed(line: str, p: Path, overrides: Sequence[Override]) -> str:
    """A problem line prefixed with where it comes from: the ``--set`` that set its field,
    else the file."""
    field = line.partition(":")[0]
    for o in overrides:
        if field == o.path or any(x.startswith(y + c) for x, y in ((field, o.path),
                                                                   (o.path, field))
                                  for c in ".["):
            return f"--set {o.text}: {line}"
    return f"{p}: {line}"
