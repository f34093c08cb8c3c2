"""The config's ``[realism]`` table: the imperfections of real robots, all off by default.

What each term perturbs (the model itself is :mod:`swarm.realism`):

- sensing — what robot i is told of its pose, the (x_i, y_i, θ_i) every term of eqs. (4)-(7)
  and (16)-(18) is evaluated at: a tracking system's frames at ``pose_rate`` (Hz; every tick
  without it), each arriving ``pose_latency`` s after it was taken, with Gaussian noise
  (``pose_sigma`` on x and y, ``heading_sigma`` on θ) and, with probability
  ``outlier_rate`` per frame and robot, a position error of σ ``outlier_sigma`` instead;
- actuation — the wheel speeds eq. (2) turns into (u, ω) for eq. (1): after the saturation,
  quantised to ``wheel_quantum`` rad/s, through a first-order lag of time constant
  ``wheel_lag`` s, and ``slip``: each wheel loses a fraction drawn uniformly from
  [0, ``slip``] of its speed, every tick;
- network — ``loss`` (fraction) and ``delay_ms`` per message kind, injected in the role seam
  as whole-run ``drop`` and ``delay`` faults (:mod:`bus.faults`, one mechanism): realtime runs
  only, since a lockstep run waits for every message (its loss is a missed deadline, which
  a ``drop`` fault of ``[[faults]]`` already gives).
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field
from pydantic_core import PydanticCustomError

from swarm.wire.keys import Kind

__all__ = ["NET_KINDS", "NetKind", "RealismConfig", "kind_among", "realism_problems"]

_NonNegative = Annotated[float, Field(ge=0, le=1e12, allow_inf_nan=False, strict=True)]
_Fraction = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False, strict=True)]
_Rate = Annotated[float, Field(gt=0, le=1e12, allow_inf_nan=False, strict=True)]

def kind_among(kinds: tuple[Kind, ...]) -> BeforeValidator:
    """A config field's check that it names one of ``kinds`` (a topic's :class:`Kind`), with
    pydantic's own message for a value not among them."""
    quoted = [repr(k.value) for k in kinds]
    expected = f"{', '.join(quoted[:-1])} or {quoted[-1]}"

    def check(value: object) -> Kind:
        if isinstance(value, str) and value in kinds:
            return Kind(value)
        raise PydanticCustomError("literal_error", "Input should be {expected}",
                                  {"expected": expected})

    return BeforeValidator(check)


NET_KINDS = (Kind.STATE, Kind.CMD, Kind.POSE, Kind.REF, Kind.CLOCK, Kind.STATUS)
"""The kinds of message the network terms act on, each published by one role (not the
world's ``[realism]`` truth, which only the log hears, nor the events)."""
NetKind = Annotated[Kind, kind_among(NET_KINDS)]


class RealismConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    pose_sigma: _NonNegative = 0.0
    """σ of the sensed x and y (config length unit)."""
    heading_sigma: _NonNegative = 0.0
    """σ of the sensed θ (rad)."""
    pose_rate: _Rate | None = None
    """Frames per second of the tracking system (e.g. 30 for vision); every tick without."""
    pose_latency: _NonNegative = 0.0
    """Seconds from a frame being taken to its reading reaching the robot."""
    outlier_rate: _Fraction = 0.0
    """Probability per frame and robot that the position error is an outlier's."""
    outlier_sigma: _NonNegative = 0.0
    """σ of an outlier's position error (config length unit)."""
    wheel_lag: _NonNegative = 0.0
    """Time constant τ (s) of the wheels' first-order response to a commanded speed."""
    wheel_quantum: _NonNegative = 0.0
    """Resolution of a commanded wheel speed (rad/s): speeds are rounded to its multiples."""
    slip: _Fraction = 0.0
    """Largest fraction of a wheel's speed lost to slip in a tick (uniform in [0, slip])."""
    loss: dict[NetKind, _Fraction] = {}
    """Fraction of the publications of each kind lost (realtime runs), e.g. {pose = 0.05}."""
    delay_ms: dict[NetKind, Annotated[float, Field(gt=0, le=1e6, allow_inf_nan=False,
                                                   strict=True)]] = {}
    """Milliseconds each publication of a kind is held (realtime runs)."""

    @property
    def senses(self) -> bool:
        """Whether a robot is told anything but its exact pose of this tick."""
        return (self.pose_sigma > 0 or self.heading_sigma > 0 or self.pose_rate is not None
                or self.pose_latency > 0 or (self.outlier_rate > 0 and self.outlier_sigma > 0))

    @property
    def actuates(self) -> bool:
        """Whether the wheels turn at anything but the saturated commanded speed."""
        return self.wheel_lag > 0 or self.wheel_quantum > 0 or self.slip > 0

    @property
    def plant(self) -> bool:
        """Whether the simulated plant has any term (sensing or actuation)."""
        return self.senses or self.actuates

    @property
    def network(self) -> bool:
        return any(v > 0 for v in self.loss.values()) or bool(self.delay_ms)


def realism_problems(r: RealismConfig, *, lockstep: bool, sim_plant: bool, dt: float,
                     duration: float) -> list[str]:
    """What the terms need of the rest of the config, one line per problem."""
    problems = []
    if r.wheel_lag >= duration:
        problems.append(f"realism.wheel_lag: {r.wheel_lag:g} s is not shorter than the run "
                        f"(run.duration = {duration:g} s): the wheels would never follow a "
                        "command")
    if r.network and lockstep:
        problems.append("realism.loss / realism.delay_ms: the network terms act in realtime "
                        "runs only (a lockstep run waits for every message; [[faults]] drop "
                        "gives its missed deadlines)")
    if r.plant and not sim_plant:
        problems.append("realism: the sensing and actuation terms model the simulated plant; "
                        "real robots (plant.kind = \"ros2\") bring their own")
    if r.pose_rate is not None and r.pose_rate * dt > 1 + 1e-9:
        problems.append(f"realism.pose_rate: {r.pose_rate:g} Hz is faster than the ticks "
                        f"(1 / run.dt = {1 / dt:g} Hz): a robot reads its pose once a tick")
    return problems
