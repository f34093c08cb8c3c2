"""Run configuration: TOML validated by pydantic models that reject unknown keys.

Units are whatever the config file uses consistently; the paper configs use centimetres and
seconds (k_g multiplies a gradient in 1/cm). Every problem is reported with the dotted path of
the field it concerns, one line each, by :func:`load_config` raising :class:`ConfigError`.
"""

from __future__ import annotations

import copy
import itertools
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    SerializerFunctionWrapHandler,
    ValidationError,
    model_serializer,
)

from swarm.config.controller import ControllerConfig, controller_problems, run_digest
from swarm.config.faults import FaultConfig, FaultKind, fault_problems
from swarm.config.obstacles import AvoidanceConfig, ObstacleConfig, obstacle_problems
from swarm.config.overrides import Override, OverrideError, apply_overrides, file_digest
from swarm.config.paths import (
    Lemniscate,
    Segment,
    Steer,
    Waypoints,
    default_turn_rate,
    path_problems,
    plan_of,
    top_speed,
)
from swarm.config.problems import describe
from swarm.config.realism import NetKind, RealismConfig, realism_problems
from swarm.config.ros2 import PlantConfig, PlantKind, Ros2Config, ros2_problems
from swarm.config.safety import SafetyConfig, safety_problems, start_margins
from swarm.config.spacing import starts_within
from swarm.wire.keys import route_of
from swarm.wire.messages import LIMIT

__all__ = [
    "MAX_CONFIG_BYTES",
    "MAX_ID",
    "MAX_TICKS",
    "Config",
    "ConfigError",
    "FaultConfig",
    "FaultKind",
    "Mode",
    "config_digest",
    "config_warnings",
    "load_config",
    "metres_per_unit",
    "parse_config",
    "read_config",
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
    """The ``[run]`` table: how long, at which period, in which time mode, with which seed."""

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
    """A virtual leader: its start and its path (one of u and omega, segments, waypoints,
    lemniscate, steer: :mod:`swarm.config.paths`)."""

    id: Id
    start: Pose
    u: Finite | None = None
    """u_rlv, linear velocity of the virtual leader (constant)."""
    omega: Finite | None = None
    """ω_rlv, angular velocity of the virtual leader (rad/s, constant)."""
    segments: list[Segment] | None = None
    waypoints: Waypoints | None = None
    lemniscate: Lemniscate | None = None
    steer: Steer | None = None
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


class Config(_Model):
    """A whole validated config (one TOML file): every table, cross-checked (``parse_config``,
    ``load_config``); what every role, both simulators and the tools read."""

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
    obstacles: list[ObstacleConfig] = []
    """Static discs and walls in the field (:mod:`swarm.config.obstacles`)."""
    avoidance: AvoidanceConfig = AvoidanceConfig()
    """The gains of the law's obstacle term (:mod:`swarm.law.obstacles`)."""
    safety: SafetyConfig | None = None
    """The barrier-certificate safety filter (:mod:`swarm.law.safety`); None: off."""
    controller: ControllerConfig | None = None
    """A user's control law (:mod:`swarm.config.controller`); absent: the paper's."""

    @model_serializer(mode="wrap")
    def _without_absent_tables(self, handler: SerializerFunctionWrapHandler) -> Any:
        """An absent ``[controller]`` or ``[safety]`` is left out of the config's dumps (a
        trajectory's ``config_json``, the log's metadata), which stay what they were before
        those tables existed."""
        out = handler(self)
        if isinstance(out, dict):
            for table in ("controller", "safety"):
                if getattr(self, table) is None:
                    out.pop(table, None)
        return out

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
        """The run's ticks: duration / dt."""
        return round(self.run.duration / self.run.dt)

    @property
    def control_period_ticks(self) -> int:
        """World ticks per realtime control period (the agents' stagger)."""
        return max(1, round(1.0 / (self.realtime.control_rate * self.run.dt)))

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
        problems += path_problems(
            f"leaders[{k}]", lv.start, lv.u, lv.omega, lv.segments, lv.waypoints, lv.lemniscate,
            lv.steer, r=cfg.robot.wheel_radius, axle=cfg.robot.axle_length,
            limit=cfg.robot.max_wheel_speed, dt=cfg.run.dt, duration=cfg.run.duration,
            realtime=cfg.run.mode is Mode.REALTIME)

    problems += fault_problems(cfg.faults, set(cfg.robot_ids), cfg.run.duration)
    problems += [] if cfg.controller is None else controller_problems(cfg.controller)
    problems += realism_problems(cfg.realism, lockstep=cfg.run.mode is Mode.LOCKSTEP,
                                 sim_plant=bool(cfg.robot_ids_on(PlantKind.SIM)), dt=cfg.run.dt,
                                 duration=cfg.run.duration)
    real = cfg.robot_ids_on(PlantKind.ROS2)
    source = "plant.kind" if cfg.plant.kind is PlantKind.ROS2 else next(
        (f"robots[{k}].plant" for k, rc in enumerate(cfg.robots) if rc.plant is PlantKind.ROS2),
        "")
    problems += ros2_problems(cfg.ros2, source=source, realtime=cfg.run.mode is Mode.REALTIME,
                              time_scale=cfg.realtime.time_scale, robot_ids=real)
    sf = cfg.safety
    problems += safety_problems(
        sf, r_d=pot.r_d, R_s=pot.R_s, axle_length=cfg.robot.axle_length,
        v_max=cfg.robot.max_speed, ids=ids, real_robots=real, require=cfg.ros2.require_safety,
        period=cfg.run.dt if cfg.run.mode is Mode.LOCKSTEP else max(
            cfg.run.dt, 1 / cfg.realtime.control_rate),
        close_starts=starts_within([r.start[:2] for r in cfg.robots], sf.radius)
        if sf is not None and sf.radius > 0 else [])
    problems += start_margins(sf, cfg.robot.axle_length, [
        (f"robots[{k}]", r.start) for k, r in enumerate(cfg.robots)], cfg.obstacles)
    problems += obstacle_problems(
        cfg.obstacles, cfg.avoidance,
        [(f"robots[{k}]", (r.start[0], r.start[1])) for k, r in enumerate(cfg.robots)]
        + [(f"leaders[{k}]", (lv.start[0], lv.start[1])) for k, lv in enumerate(cfg.leaders)],
        pot.r_d, pot.R_s)
    if not pot.c < pot.r_d:
        return problems  # the distance checks below need a valid barrier
    for a, b, d in starts_within([r.start[:2] for r in cfg.robots], pot.c):
        problems.append(
            f"robots[{a}].start, robots[{b}].start: robots {ids[a]} and {ids[b]} start "
            f"{d:g} apart, not farther than c = {pot.c:g} (infinite barrier)"
        )

    return problems


def config_warnings(cfg: Config) -> list[str]:
    """What a valid config does that the paper does not guarantee, one line each (``swarm
    check`` prints them): §6.2 keeps the formation's orientation with two leaders exactly r_d
    apart on equal paths; other leaders (two groups each behind its own, different paths) run,
    without that guarantee."""
    lines = []
    r_d = cfg.potential.r_d
    for (ka, la), (kb, lb) in itertools.combinations(enumerate(cfg.leaders), 2):
        if _path_of(la, cfg) != _path_of(lb, cfg):
            lines.append(f"leaders[{kb}]: its path differs from leaders[{ka}]'s: §6.2's "
                         "orientation guarantee needs equal velocities")
        off = math.dist(la.start[:2], lb.start[:2])
        if not math.isclose(off, r_d, rel_tol=_OFFSET_RTOL):
            lines.append(f"leaders[{ka}].start, leaders[{kb}].start: leaders {la.id} and {lb.id} "
                         f"are {off:g} apart: §6.2's orientation guarantee needs "
                         f"||r_lvij|| = r_d = {r_d:g}")
    return lines


def _path_of(lv: LeaderConfig, cfg: Config) -> tuple[Any, ...]:
    """What makes two leaders' velocities equal at every tick: their pieces (a waypoint
    plan's depend on the start), or their lemniscate and start heading."""
    if lv.steer is not None:
        return lv.steer, None
    if lv.lemniscate is not None:
        return lv.lemniscate, lv.start[2]
    m = cfg.robot
    return plan_of(lv.start, lv.u, lv.omega, lv.segments, lv.waypoints,
                   default_turn_rate(m.wheel_radius, m.max_wheel_speed, m.axle_length)), None


def _reach_problems(cfg: Config) -> list[str]:
    """Every robot and leader stays within the wire's range (±LIMIT) for the whole run, at
    its top speed: a pose the wire refuses would silently take the robot out of the run."""
    problems = []
    movers = [(f"robots[{k}]", r.start, cfg.robot.max_speed) for k, r in enumerate(cfg.robots)]
    movers += [(f"leaders[{k}]", lv.start, top_speed(lv.u, lv.segments, lv.waypoints,
                                                     lv.lemniscate, lv.steer, cfg.robot.max_speed))
               for k, lv in enumerate(cfg.leaders)]
    for where, (x, y, _), speed in movers:
        reach = max(abs(x), abs(y)) + speed * cfg.run.duration
        if reach > LIMIT:
            problems.append(
                f"{where}.start: starting at ({x:g}, {y:g}) at up to {speed:g} per s for "
                f"{cfg.run.duration:g} s, it can reach {reach:.3g}, beyond ±{LIMIT:g}, the "
                "wire's range")
    return problems


def parse_config(data: dict[str, Any], base: Path | None = None) -> Config:
    """Validate a parsed TOML document; raise ConfigError listing every problem: those of
    single fields, and the relations between the fields that are valid (a negative k1 does
    not hide c > r_d). With ``base`` (the directory of the file the document came from), a
    ``[controller]`` file is found relative to it now (one line if it is not there); else it
    is looked for, when needed, relative to the working directory."""
    try:
        cfg = Config.model_validate(data)
    except ValidationError as err:
        lines = describe(err, Config)
        stand_in = _stand_in(data, err)
        if stand_in is not None:
            cfg, replaced = stand_in
            lines += [line for line in _physics_problems(cfg) if not _about(line, replaced)]
        raise ConfigError(lines) from None
    problems = _physics_problems(cfg)
    if problems:
        raise ConfigError(problems)
    if base is None or cfg.controller is None:
        return cfg
    try:
        # pydantic's own copy: the table is valid, and what located() found is kept
        return BaseModel.model_copy(cfg, update={"controller": cfg.controller.located(base)})
    except ValueError as err:
        raise ConfigError([str(err)]) from None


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
                base: Path | None = None, overrides: Sequence[Override] = ()
                ) -> tuple[Config, bytes]:
    """Read a TOML config file once and validate it, with ``overrides`` set in its document
    first (:mod:`swarm.config.overrides`: validated exactly as the file is): the config and
    the very bytes it was validated from (what ``swarm up`` hands every role, and the log
    records). A ``[controller]``'s file is relative to ``base``, by default the config's
    directory, and its source must be there. With ``sha256``, a config whose
    :func:`config_digest` (its bytes, the overrides, a controller's source) is another is
    refused, in one line: not the config that was checked."""
    p = Path(path)
    data = _bytes_of(p)
    try:
        cfg = _parsed(p, data, p.parent if base is None else base, overrides)
    except ConfigError:
        if sha256 is not None and (got := file_digest(data, overrides)) != sha256:
            raise _not_checked(p, got, sha256, "") from None
        raise
    if sha256 is not None and (got := config_digest(cfg, data, overrides)) != sha256:
        raise _not_checked(p, got, sha256, "" if cfg.controller is None
                           else f" with the source of controller {cfg.controller.function}")
    return cfg, data


def _parsed(p: Path, data: bytes, base: Path, overrides: Sequence[Override]) -> Config:
    text = _text_of(p, data)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError([f"{p}: invalid TOML: {err}"]) from None
    try:
        return parse_config(apply_overrides(doc, overrides), base)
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


def _not_checked(p: Path, got: str, want: str, what: str) -> ConfigError:
    return ConfigError([f"{p}: not the config that was checked (its SHA-256{what} is "
                        f"{got[:16]}..., the checked one's {want[:16]}...)"])


def config_digest(cfg: Config, data: bytes, overrides: Sequence[Override] = ()) -> str:
    """The SHA-256 every role of the run of ``cfg`` (read from ``data``, with ``overrides``)
    must have: the file's bytes', with the overrides' texts
    (:func:`swarm.config.overrides.file_digest`), joined with its controller's source if it
    names one (ValueError if that source is gone)."""
    return run_digest(file_digest(data, overrides),
                      None if cfg.controller is None else cfg.controller.source)
