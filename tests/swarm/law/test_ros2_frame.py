"""The map between the config's frame (θ = 0 along +y, config units) and a ROS 2 robot's
(REP 103: metres, yaw = 0 along +x), checked on poses worked out by hand."""

from __future__ import annotations

import math

import pytest

from swarm.law.ros2_frame import FrameMap

HALF_PI = math.pi / 2


def test_identity_origin_turns_the_heading_convention_only() -> None:
    f = FrameMap(0.0, 0.0, 0.0, 0.01)
    # 100 cm along +x, facing +y (θ = 0) is 1 m along +x with yaw π/2.
    assert f.to_ros(100.0, 0.0, 0.0) == pytest.approx((1.0, 0.0, HALF_PI))
    assert f.to_config(1.0, 0.0, HALF_PI) == pytest.approx((100.0, 0.0, 0.0))


def test_origin_shifted_and_turned() -> None:
    # The config's origin at (2, 1) m, its +x axis along the robots' +y.
    f = FrameMap(2.0, 1.0, HALF_PI, 0.01)
    assert f.to_ros(100.0, 0.0, 0.0) == pytest.approx((2.0, 2.0, math.pi))
    assert f.to_ros(0.0, 50.0, -HALF_PI) == pytest.approx((1.5, 1.0, HALF_PI))
    for pose in [(12.5, -40.0, 0.3), (-300.0, 7.0, -2.9)]:
        assert f.to_config(*f.to_ros(*pose)) == pytest.approx(pose)


def test_odometry_from_the_start_pose() -> None:
    start = (125.0, 125.0, HALF_PI)  # facing -x in the config (R(θ) = [-1, 0])
    f = FrameMap.at_start(start, 0.01)
    assert f.to_config(0.0, 0.0, 0.0) == pytest.approx(start)
    # Odometry: 0.5 m straight ahead, then facing its left (yaw +π/2): 50 cm along -x,
    # now facing -y (θ = π).
    x, y, th = f.to_config(0.5, 0.0, HALF_PI)
    assert (x, y) == pytest.approx((75.0, 125.0))
    assert abs(math.remainder(th - math.pi, math.tau)) < 1e-12
