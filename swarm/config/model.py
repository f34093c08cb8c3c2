"""Run configuration: TOML validated by pydantic models that reject unknown keys.

Units are whatever the config file uses consistently; the paper configs use centimetres and
seconds (k_g multiplies a gradient in 1/cm). Every problem is reported with the dotted path of
the field it concerns, one line each, by :func:`load_config` raising :class:`ConfigError`:
the single fields' (:mod:`swarm.config.problems`), the relations between them
(:mod:`swarm.config.checks`).
"""

from __future__ import annotations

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

from swarm.config.basics import MAX_ID, MAX_TICKS, ConfigError, Mode, metres_per_unit
from swarm.config.checks import config_warnings, physics_problems
from swarm.config.controller import ControllerConfig, run_digest
from swarm.config.faults import FaultConfig, FaultKind
from swarm.config.files import MAX_CONFIG_BYTES, bytes_of, text_of
from swarm.config.obstacles import AvoidanceConfig, ObstacleConfig
from swarm.config.overrides import Override, OverrideError, apply_overrides, file_digest
from swarm.config.paths import Lemniscate, Segment, Steer, Waypoints
from swarm.config.problems import about, describe, stand_in
from swarm.config.realism import NetKind, RealismConfig
from swarm.config.ros2 import PlantConfig, PlantKind, Ros2Config
from swarm.config.safety import SafetyConfig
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

# Strict: a TOML string ("0.01") or boolean (true) where a number belongs is an error, not
# silently converted; integers are still accepted for floats. Every number stays within
# the wire's range (swarm.wire.messages.LIMIT), so no config value is one a message refuses.
Positive = Annotated[float, Field(gt=0, le=LIMIT, allow_inf_nan=False, strict=True)]
Finite = Annotated[float, Field(ge=-LIMIT, le=LIMIT, allow_inf_nan=False, strict=True)]
Pose = tuple[Finite, Finite, Finite]
Id = Annotated[int, Field(ge=0, le=MAX_ID, strict=True)]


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
        standing = stand_in(Config, data, err)
        if standing is not None:
            cfg, replaced = standing
            lines += [line for line in physics_problems(cfg) if not about(line, replaced)]
        raise ConfigError(lines) from None
    problems = physics_problems(cfg)
    if problems:
        raise ConfigError(problems)
    if base is None or cfg.controller is None:
        return cfg
    try:
        # pydantic's own copy: the table is valid, and what located() found is kept
        return BaseModel.model_copy(cfg, update={"controller": cfg.controller.located(base)})
    except ValueError as err:
        raise ConfigError([str(err)]) from None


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
    data = bytes_of(p)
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
    text = text_of(p, data)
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
