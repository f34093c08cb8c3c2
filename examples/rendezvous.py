"""Rendezvous by consensus: every robot drives toward its neighbours' positions.

The consensus protocol of Olfati-Saber & Murray (2004), "Consensus problems in networks of
agents with switching topology and time-delays", IEEE TAC 49(9), eq. (2) —
ẋ_i = Σ_{j ∈ N_i} (x_j − x_i) — in the switching, nearest-neighbour form Jadbabaie, Lin &
Morse (2003) analyse: N_i is the robots within R_s. On a graph that stays connected the
positions agree: the robots meet. Each robot runs the single-integrator velocity
v_i = k Σ_{j ∈ N_i} (p_j − p_i) on its unicycle with :func:`swarm.law.controller.toward`
(the velocity's component along the heading, and a turn toward it).

Run it: ``swarm sim configs/rendezvous.toml`` (``docs/controllers.md``).
"""

import math

from swarm.law.controller import toward

PARAMS = {"gain": 0.5, "turn_gain": 2.0, "max_speed": 30.0}
"""gain: k of v_i (1/s); turn_gain: k_ω (1/s); max_speed: |v_i| is capped to it (length/s)."""


def control(robot, neighbours, reference, params):
    """(u, ω) of robot i toward the consensus velocity of its neighbours (none: it stays)."""
    vx = sum(n.x - robot.x for n in neighbours) * params["gain"]
    vy = sum(n.y - robot.y for n in neighbours) * params["gain"]
    speed = math.sqrt(vx * vx + vy * vy)
    if speed > params["max_speed"]:
        vx, vy = vx * params["max_speed"] / speed, vy * params["max_speed"] / speed
    u, omega = toward(robot.theta, vx, vy, params["turn_gain"])
    return u, omega, {"speed": min(speed, params["max_speed"])}
