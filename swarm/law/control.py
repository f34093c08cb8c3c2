"""Robot i's control law: formation (5)-(7), tracking (16)-(18), combined (19)-(22).

The one spelling of these equations: :func:`steer` (and :func:`wrap`), in plain floats and
``math`` only, which the agent process and ``swarm sim --exact`` call through
:func:`control_step`, and the compiled fast sim (:mod:`swarm.sim.kernel`) compiles as it is.
``math``'s functions are the C library's, never numpy's run-time-dispatched SIMD kernels,
so the result does not depend on the CPU's vector extensions; there is no numpy here, so an
agent process does not load it. The gains and the body come in a
:class:`swarm.law.params.LawParams` its caller builds once from the config. A user's
controller (``[controller]``, :mod:`swarm.law.controller`) takes the paper's law's place in
:func:`control_step`, the one place any controller's (u, ω) becomes a wheel command.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from typing import TYPE_CHECKING, NamedTuple

from swarm.law.gradient import gradient
from swarm.law.obstacles import with_obstacles
from swarm.law.params import Body, Gains, LawParams
from swarm.law.safety import PASSED, STOPPED, safety_filter
from swarm.law.wheels import unicycle_to_wheels
from swarm.wire.messages import NO_PEER, Extra, LeaderRef, WheelCommand

if TYPE_CHECKING:
    from swarm.law.controller import Controller

__all__ = ["NO_REFERENCE", "Command", "Reference", "control_step", "robot_command",
           "safe_command", "steer", "wheel_command", "wrap"]


class Reference(NamedTuple):
    """A virtual leader's state at this tick: pose and (u_rlv, ω_rlv)."""

    x: float
    y: float
    theta: float
    u: float
    omega: float

    @classmethod
    def of(cls, ref: LeaderRef) -> Reference:
        return cls(ref.x, ref.y, ref.theta, ref.u, ref.omega)


class Command(NamedTuple):
    u: float
    omega: float
    theta_d: float
    """θ_id of eq. (7) in its consistent form (θ_i itself where ∇V_i = 0)."""
    neighbours: list[bool]
    """Mask over the peers given: which were within R_s."""
    collision: bool


NO_REFERENCE = Reference(0.0, 0.0, 0.0, 0.0, 0.0)
"""What :func:`steer` is given for a robot that follows no leader (with ``follows`` False)."""


def wrap(a: float) -> float:
    """Angle wrapped to (-π, π], exactly: fmod is exact, and so is the one ±2π that follows
    (Sterbenz: the value is within a factor 2 of 2π), so this is the IEEE remainder
    ``math.remainder(a, 2π)`` with -π sent to π."""
    w = math.fmod(a, math.tau)
    if w > math.pi:
        w -= math.tau
    elif w < -math.pi:
        w += math.tau
    return math.pi if w == -math.pi else w


def steer(x: float, y: float, th: float, gx: float, gy: float, follows: bool, ref: Reference,
          k: Gains) -> tuple[float, float, float]:
    """(u_i, ω_i, θ_id) for robot i at (x, y, θ) with ∇_{r_i} V_i = (gx, gy).

    Formation, eqs. (5)-(7): u_f = -k_g ∇V_i·R_i with R_i = [-sin θ, cos θ] (the expansion
    of eq. (5)); ω_f = -k_a wrap(θ_i - θ_id) with θ_id = atan2(∂V/∂x, -∂V/∂y), the heading
    whose R(θ_id) points along -∇V_i (θ_i itself where ∇V_i = 0). Eq. (7) as printed,
    atan2(-∂V/∂y, -∂V/∂x), is the standard angle of -∇V, which under eq. (1)'s heading
    convention is perpendicular to it. Tracking, eqs. (17)-(18), with E_p of eq. (16) and
    R_ni = [cos θ, sin θ]; a follower (``follows``) adds them, as eqs. (19)-(22).
    """
    s, c = math.sin(th), math.cos(th)
    u = -k.k_g * (-gx * s + gy * c)
    theta_d = th if gx == 0.0 and gy == 0.0 else math.atan2(gx, -gy)
    omega = -k.k_a * wrap(th - theta_d)
    if follows:
        ex, ey = ref.x - x, ref.y - y
        along = -ex * s + ey * c  # E_p^T R_i
        cross = ex * c + ey * s  # E_p^T R_ni
        u += k.k1 * along + ref.u * math.cos(ref.theta - th)
        omega += -k.k2 * ref.u * cross + k.k3 * math.sin(ref.theta - th) + ref.omega
    return u, omega, theta_d


def robot_command(
    pose: tuple[float, float, float],
    peers_xy: Iterable[Sequence[float]],
    ref: Reference | None,
    law: LawParams,
) -> Command:
    """(u_i, ω_i) for robot i from its pose, its peers' positions (x, y) and its leader:
    :func:`swarm.law.gradient.gradient` and the obstacles' terms
    (:func:`swarm.law.obstacles.with_obstacles`), then :func:`steer`."""
    x, y, th = pose
    g = gradient(x, y, peers_xy, law.field)
    gx, gy = with_obstacles(x, y, g.gx, g.gy, law.obstacles)
    u, omega, theta_d = steer(x, y, th, gx, gy, ref is not None,
                              NO_REFERENCE if ref is None else ref, law.gains)
    return Command(u, omega, theta_d, g.neighbours, g.collision)


def wheel_command(u: float, omega: float, b: Body) -> tuple[float, float]:
    """Wheel speeds (ω_e, ω_d) for (u, ω), the inverse of eq. (2); the world saturates them."""
    return unicycle_to_wheels(u, omega, b.r, b.L)


def control_step(
    me: int,
    tick: int,
    t: float,
    pose: tuple[float, float, float],
    peer_ids: Sequence[int],
    peers: Sequence[Sequence[float]],
    ref: Reference | None,
    law: LawParams,
    *,
    controller: Controller | None = None,
    on_fault: Callable[[str], None] | None = None,
    peer_ticks: Sequence[int] = (),
    ref_tick: int = NO_PEER,
) -> WheelCommand:
    """Robot ``me``'s command at tick k: its controller's (u, ω) — the paper's law
    (:func:`robot_command`) or ``controller``, a user's (:mod:`swarm.law.controller`) — then
    :func:`wheel_command`, with N_i (the peers given that were within R_s) in the order given.

    The one control step: the agent process publishes it, ``swarm sim`` applies it, the
    synthetic logs and ``swarm replay --verify`` recompute it. Peers are (x, y, θ) (the
    paper's law uses x, y) and go in id order, so every caller sums the neighbours
    identically. A user controller's extras go into the command; its fault (it raised,
    returned no number, overran its budget) makes the command a stop, described to
    ``on_fault``. With ``law.safety`` on, the controller's (u, ω) — whichever controller —
    goes through :func:`safe_command` before it becomes wheel speeds. ``peer_ticks`` (as
    ``peer_ids``) and ``ref_tick`` say which inputs it used; the command records those of its
    neighbours.
    """
    if controller is None:
        cmd = robot_command(pose, peers, ref, law)
        nominal_u, nominal_omega = cmd.u, cmd.omega
        theta_d, collision = cmd.theta_d, cmd.collision
        near = [n for n, inside in enumerate(cmd.neighbours) if inside]
        extras = []
    else:
        out = controller.command(me, tick, t, pose, peer_ids, peers, ref, law.field)
        if out.fault and on_fault is not None:
            on_fault(out.fault)
        nominal_u, nominal_omega = out.u, out.omega
        theta_d, collision, near = pose[2], out.collision, out.near
        extras = [Extra(name=k, value=v) for k, v in out.extras]
    u, omega, verdict = safe_command(nominal_u, nominal_omega, pose, peers, law)
    wl, wr = wheel_command(u, omega, law.body)
    filtered = law.safety.on
    return WheelCommand(id=me, tick=tick, t=t, w_left=wl, w_right=wr, u=u, omega=omega,
                        theta_d=theta_d, neighbours=[peer_ids[n] for n in near],
                        collision=collision,
                        neighbour_ticks=[peer_ticks[n] for n in near] if peer_ticks else [],
                        ref_tick=ref_tick if ref is not None else NO_PEER, extras=extras,
                        nominal_u=nominal_u if filtered else 0.0,
                        nominal_omega=nominal_omega if filtered else 0.0,
                        intervened=verdict != PASSED, stopped=verdict == STOPPED)


def safe_command(u: float, omega: float, pose: tuple[float, float, float],
                 peers: Sequence[Sequence[float]], law: LawParams) -> tuple[float, float, int]:
    """Any controller's (u, ω) through the safety filter (:mod:`swarm.law.safety`) against
    the peers at (x, y, θ) and the obstacles: the filtered (u, ω) and the verdict
    (``PASSED``, ``INTERVENED``, ``STOPPED``); untouched, ``PASSED``, without ``[safety]``."""
    if not law.safety.on:
        return u, omega, PASSED
    return safety_filter(u, omega, pose, peers, law.safety, law.body, law.obstacles)
