"""A distance-based formation: each bonded pair of robots keeps its desired distance.

The gradient law of Krick, Broucke & Francis (2009), "Stabilisation of infinitesimally rigid
formations of multi-robot networks", Int. J. Control 82(3), eq. (3):
ṗ_i = −Σ_{j : (i,j) ∈ E} (‖p_i − p_j‖² − d_ij²)(p_i − p_j), the negative gradient of
φ = ¼ Σ_{(i,j) ∈ E} (‖p_i − p_j‖² − d_ij²)², which is locally exponentially stable for an
infinitesimally rigid graph (a triangle is one). Only a robot's bonded neighbours within R_s
count (a bond out of sensing range is unknown to it). Each robot runs that velocity, scaled
by ``gain``, on its unicycle with :func:`swarm.law.controller.toward`.

``bonds`` lists the graph as [i, j, d_ij] (ids, length in the config's unit), each pair once.
Run it: ``swarm sim configs/distance_formation.toml`` (``docs/controllers.md``).
"""

import math

from swarm.law.controller import toward

PARAMS = {"bonds": [], "gain": 1e-4, "turn_gain": 2.0, "max_speed": 40.0}
"""bonds: [[i, j, d_ij], ...]; gain: the law's k (1/(length² s)); turn_gain: k_ω (1/s);
max_speed: |ṗ_i| is capped to it (length/s)."""


def control(robot, neighbours, reference, params):
    """(u, ω) of robot i down the gradient of its bonds' distance errors; the mean squared
    distance error of its bonds in range as an extra."""
    want = {}
    for i, j, d in params["bonds"]:
        if robot.id in (i, j):
            want[j if i == robot.id else i] = d
    vx = vy = err = 0.0
    seen = 0
    for n in neighbours:
        if n.id in want:
            dx, dy = robot.x - n.x, robot.y - n.y
            d_want = want[n.id]
            e = dx * dx + dy * dy - d_want * d_want
            vx -= e * dx
            vy -= e * dy
            off = math.sqrt(dx * dx + dy * dy) - d_want
            err += off * off
            seen += 1
    vx, vy = vx * params["gain"], vy * params["gain"]
    speed = math.sqrt(vx * vx + vy * vy)
    if speed > params["max_speed"]:
        vx, vy = vx * params["max_speed"] / speed, vy * params["max_speed"] / speed
    u, omega = toward(robot.theta, vx, vy, params["turn_gain"])
    return u, omega, {"bond_error_rms": math.sqrt(err / seen) if seen else 0.0}
