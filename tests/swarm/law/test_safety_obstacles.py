"""The safety filter's obstacle rows as mathematics: the row is the barrier condition of
h_io = ‖p - q_o‖² - (ρ_o + radius + d)² (its a·z is -dh/dt, its b is γ h), a projected point
moved on the row's boundary never enters the margin, inside it the robot backs out or stops,
an obstacle beyond the row's reach cannot be broken by any command within the wheel limits,
and a robot driven straight at a disc or a wall — the law's obstacle term off — never brings
its centre closer than the radius to the surface, though without the filter it drives in."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarm.config.model import parse_config
from swarm.law.control import Reference, control_step
from swarm.law.obstacles import surface
from swarm.law.params import NO_SAFETY, LawParams, Obstacles, Safety
from swarm.law.physics import wheel_step
from swarm.law.safety import (
    INTERVENED,
    PASSED,
    STOPPED,
    barrier_row,
    obstacle_row,
    safety_filter,
)

CONFIGS = Path(__file__).parents[3] / "configs"
RADIUS = 35.0

DISC = {"center": [0.0, 300.0], "radius": 40.0}
WALL = {"ends": [[-150.0, 300.0], [150.0, 320.0]], "radius": 5.0}


def _law(*obstacles: dict[str, Any], **safety: object) -> LawParams:
    doc = tomllib.loads((CONFIGS / "one_leader.toml").read_text())
    doc["obstacles"] = list(obstacles)
    doc["safety"] = {"radius": RADIUS, **safety}
    return LawParams.of(parse_config(doc))


def _h(px: float, py: float, j: int, o: Obstacles, sf: Safety) -> float:
    """h_io at the projected point p, from the obstacle's core as the config gives it."""
    _, ex, ey, _ = surface(px, py, j, o)
    return ex * ex + ey * ey - (o.radius[j] + RADIUS + sf.d) ** 2


def _projected(x: float, y: float, th: float, d: float) -> tuple[float, float]:
    return x - d * math.sin(th), y + d * math.cos(th)


@pytest.mark.parametrize("shape", [DISC, WALL], ids=["disc", "wall"])
@pytest.mark.parametrize("seed", range(5))
def test_the_row_is_the_barrier_condition_of_h(shape: dict[str, Any], seed: int) -> None:
    """a·z = -dh/dt along the projected point's velocity for z = (u, d ω), and b = γ h."""
    law = _law(shape)
    sf, o = law.safety._replace(z_max=math.inf), law.obstacles  # the row however far
    rng = np.random.default_rng(seed)
    for _ in range(50):
        x, y, th = float(rng.uniform(-200, 200)), float(rng.uniform(150, 450)), float(
            rng.uniform(-math.pi, math.pi))
        px, py = _projected(x, y, th, sf.d)
        if _h(px, py, 0, o, sf) < -1e3:
            continue  # deep inside: no barrier to speak of
        a1, a2, b, binds = obstacle_row(x, y, math.sin(th), math.cos(th), 0, o, sf)
        assert binds
        assert b == pytest.approx(2 * sf.half_gain * _h(px, py, 0, o, sf), rel=1e-12, abs=1e-9)
        u, omega = float(rng.uniform(-50, 50)), float(rng.uniform(-3, 3))
        # v = u R(θ) + d ω R'(θ), R = (-sin, cos), R' = (-cos, -sin).
        vx = -u * math.sin(th) - sf.d * omega * math.cos(th)
        vy = u * math.cos(th) - sf.d * omega * math.sin(th)
        eps = 1e-4
        dh = (_h(px + eps * vx, py + eps * vy, 0, o, sf)
              - _h(px - eps * vx, py - eps * vy, 0, o, sf)) / (2 * eps)
        assert a1 * u + a2 * sf.d * omega == pytest.approx(-dh, rel=1e-6, abs=1e-4)


@pytest.mark.parametrize("shape", [DISC, WALL], ids=["disc", "wall"])
def test_on_the_rows_boundary_the_projected_point_stays_out(shape: dict[str, Any]) -> None:
    """Moving p with a·z = b exactly (the fastest approach the row allows), in steps dt with
    γ dt < 1, keeps h > 0: the squared distance to a convex set is convex, so
    h(p + v dt) ≥ h + 2e·v dt = h (1 - γ dt)."""
    law = _law(shape)
    sf, o = law.safety._replace(z_max=math.inf), law.obstacles
    dt = 0.01
    for start_x in (-40.0, 0.0, 25.0, 140.0):
        x, y, th = start_x, 150.0, 0.3  # heading towards the obstacle, a little to the left
        h0 = _h(*_projected(x, y, th, sf.d), 0, o, sf)
        for _ in range(200):  # h falls to 0.9^200 h0 at most, far above the rounding of h
            s, c = math.sin(th), math.cos(th)
            a1, a2, b, _ = obstacle_row(x, y, s, c, 0, o, sf)
            # Move the projected point straight on its row's line: z = b a / ‖a‖², so
            # a·z = b, and the point is moved as the unicycle would move it.
            nn = a1 * a1 + a2 * a2
            z1, z2 = b * a1 / nn, b * a2 / nn
            px, py = _projected(x, y, th, sf.d)
            vx, vy = -z1 * s - z2 * c, z1 * c - z2 * s
            x, y = x + vx * dt, y + vy * dt  # translate body and point together
            assert _h(px + vx * dt, py + vy * dt, 0, o, sf) > 0.0
        assert _h(*_projected(x, y, th, sf.d), 0, o, sf) < 1e-3 * h0  # it closed right in


@pytest.mark.parametrize("shape", [DISC, WALL], ids=["disc", "wall"])
def test_beyond_its_reach_no_command_within_the_wheel_limits_breaks_the_row(
        shape: dict[str, Any]) -> None:
    """Where :func:`obstacle_row` leaves the obstacle out, the row holds at every vertex of
    the wheel-limit polygon, so for every command within it; where it keeps it, it is near."""
    law = _law(shape, projection=3.0)  # κ = L/2d > 1: the polygon's far vertex is on z_2
    sf, o = law.safety, law.obstacles
    everywhere = sf._replace(z_max=math.inf)
    vertices = ((sf.v_max, 0.0), (-sf.v_max, 0.0), (0.0, sf.v_max / sf.kappa),
                (0.0, -sf.v_max / sf.kappa))
    left_out = kept = 0
    for y in np.linspace(150.0, 280.0, 261).tolist():
        for th in np.linspace(-math.pi, math.pi, 13).tolist():
            s, c = math.sin(th), math.cos(th)
            binds = obstacle_row(0.0, y, s, c, 0, o, sf)[3]
            p, q, r, _ = obstacle_row(0.0, y, s, c, 0, o, everywhere)
            if binds:
                kept += 1
                assert surface(*_projected(0.0, y, th, sf.d), 0, o)[0] < RADIUS + sf.d + 2 * (
                    sf.z_max / (2 * sf.half_gain)) + 1.0
            else:
                left_out += 1
                assert all(p * z1 + q * z2 <= r for z1, z2 in vertices)
    assert left_out and kept


def test_no_obstacle_no_safety_or_a_far_obstacle_changes_nothing() -> None:
    law = _law(DISC)
    sf, body = law.safety, law.body
    pose, peers = (0.0, 0.0, 0.2), [(0.0, 60.0, math.pi)]
    bare = safety_filter(500.0, 0.3, pose, peers, sf, body)
    assert bare[2] == INTERVENED
    assert safety_filter(500.0, 0.3, pose, peers, sf, body, law.obstacles) == bare  # far
    off = _law(DISC)._replace(safety=NO_SAFETY)
    cmd = control_step(1, 0, 0.0, (0.0, 250.0, 0.0), [], [], None, off)
    assert not cmd.intervened and (cmd.nominal_u, cmd.nominal_omega) == (0.0, 0.0)


def _drive_at(law: LawParams, start: tuple[float, float, float], steps: int) -> float:
    """One robot tracking a virtual leader that drives straight on from its start at 30 cm/s
    (through the obstacle), through :func:`control_step` — the law's obstacle term at gain 0,
    the filter as ``law`` has it — the world's wheel step between; the closest its centre
    comes to the obstacle's surface."""
    law = law._replace(obstacles=law.obstacles._replace(gain=0.0))
    x, y, th = start
    speed, closest = 30.0, math.inf
    for k in range(steps):
        t = k * law.body.dt
        ref = Reference(start[0] - speed * t * math.sin(start[2]),
                        start[1] + speed * t * math.cos(start[2]), start[2], speed, 0.0)
        cmd = control_step(1, k, t, (x, y, th), [], [], ref, law)
        x, y, th = wheel_step(x, y, th, cmd.w_left, cmd.w_right, law.body)[:3]
        closest = min(closest, surface(x, y, 0, law.obstacles)[0])
    return closest


@pytest.mark.parametrize(("shape", "start"), [
    (DISC, (0.0, 100.0, 0.0)),  # straight at its centre
    (DISC, (30.0, 100.0, 0.0)),  # off centre: slides round it
    (WALL, (0.0, 100.0, 0.0)),  # at its middle
    (WALL, (140.0, 120.0, 0.3)),  # obliquely, near its end
], ids=["disc", "disc-off-centre", "wall", "wall-oblique"])
def test_driven_at_an_obstacle_the_centre_keeps_the_radius(
        shape: dict[str, Any], start: tuple[float, float, float]) -> None:
    law = _law(shape)
    assert _drive_at(law._replace(safety=NO_SAFETY), start, 1500) < 0.0  # drives in
    closest = _drive_at(law, start, 1500)
    assert RADIUS <= closest < RADIUS + 2 * law.safety.d + 5.0  # kept out, and it came close


def test_the_whole_condition_not_half() -> None:
    """An obstacle's b is γ h, twice a pair's γ/2 h at the same geometry: a disc of radius
    ρ_o = d (so ρ_o + radius + d = radius + 2d) where a still neighbour's projected point is."""
    law = _law({"center": [0.0, 60.0], "radius": 4.0})
    sf = law.safety._replace(z_max=math.inf)
    # The neighbour at (0, 60 - d) heading +y puts its projected point at (0, 60).
    pair = barrier_row(0.0, 0.0, 0.0, 1.0, 0.0, 60.0 - sf.d, 0.0, sf)
    ob = obstacle_row(0.0, 0.0, 0.0, 1.0, 0, law.obstacles, sf)
    assert sf.d == 4.0
    assert ob[:2] == pair[:2] and ob[2] == 2 * pair[2]


def test_inside_the_margin_it_backs_out_and_on_the_core_it_stops() -> None:
    law = _law(DISC)
    sf, body, o = law.safety, law.body, law.obstacles
    # The projected point 78 from the disc's centre, 1 inside the margin 40 + 35 + 4: the row
    # asks it to move away at γ (79² - 78²) / (2 x 78) ≈ 10 cm/s. Facing the disc, a forward
    # command is turned into that retreat.
    u, _, verdict = safety_filter(20.0, 0.0, (0.0, 222.0 - sf.d, 0.0), [], sf, body, o)
    assert verdict == INTERVENED and u < -9.0
    # Facing away, 20 cm/s away from it: passes.
    assert safety_filter(20.0, 0.0, (0.0, 222.0 + sf.d, math.pi), [], sf, body, o)[2] == PASSED
    # 70 from its centre it cannot back out as fast as the row asks (96 cm/s): it stops.
    assert safety_filter(20.0, 0.0, (0.0, 230.0 - sf.d, 0.0), [], sf, body, o)[2] == STOPPED
    # On the core itself the row is 0·z ≤ b < 0: it stops.
    assert safety_filter(20.0, 0.0, (0.0, 300.0 - sf.d, 0.0), [], sf, body, o)[2] == STOPPED
