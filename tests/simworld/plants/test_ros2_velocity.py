"""The ROS 2 plant's command: eq. (2) of the saturated wheel speeds, in metres."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from simworld.plants.ros2 import velocities
from swarm.config.model import load_config

TURTLEBOTS = Path(__file__).resolve().parents[3] / "configs" / "turtlebots.toml"


def test_wheels_to_twist_by_eq_2_saturated_at_max_wheel_speed() -> None:
    cfg = load_config(TURTLEBOTS)
    r, L, lim = cfg.robot.wheel_radius, cfg.robot.axle_length, cfg.robot.max_wheel_speed
    wheels = np.array([[2.0, -2.0],      # straight ahead: u = r/2 (ω_e - ω_d)
                       [1.0, 1.0],       # on the spot: ω = -r/L (ω_e + ω_d)
                       [50.0, -50.0]])   # both over the limit: clipped to ±lim
    v, omega = velocities(wheels, cfg)
    assert v == pytest.approx([0.01 * r * 2.0, 0.0, 0.01 * r * lim])
    assert omega == pytest.approx([0.0, -r / L * 2.0, 0.0])
    assert v[2] <= 0.22  # the TurtleBot 3 Burger's top speed (m/s)
