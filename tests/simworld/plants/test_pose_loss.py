"""When a real robot's pose counts as lost: a few frames of a motion-capture stream, measured
from the stream itself; odometry only after cmd_timeout."""

from __future__ import annotations

import numpy as np
import pytest

from simworld.plants.pose_loss import LOSS_FLOOR, LOSS_FRAMES, FrameIntervals, loss_after
from swarm.wire.messages import EventKind

from .test_ros2 import Rig, rig  # noqa: F401  (the fixture)

CMD_TIMEOUT = 0.25


def test_the_streams_interval_is_its_median_gap_despite_a_dropout() -> None:
    frames = FrameIntervals()
    assert frames.typical(1) is None
    t = 100.0
    for _ in range(10):
        frames.arrived(1, t)
        t += 0.01  # 100 Hz
    frames.arrived(1, t + 0.2)  # back after a 200 ms dropout
    assert frames.typical(1) == pytest.approx(0.01)
    assert frames.typical(2) is None


@pytest.mark.parametrize(("interval", "mocap", "expect"), [
    (0.01, True, LOSS_FLOOR),            # 100 Hz: 3 frames is under the jitter floor
    (0.02, True, LOSS_FRAMES * 0.02),    # 50 Hz: 60 ms
    (0.2, True, CMD_TIMEOUT),            # 5 Hz: never later than a stale command
    (None, True, CMD_TIMEOUT),           # before the second pose
    (0.05, False, CMD_TIMEOUT),          # odometry
])
def test_loss_after(interval: float | None, mocap: bool, expect: float) -> None:
    assert loss_after(interval, mocap, CMD_TIMEOUT) == pytest.approx(expect)


def test_a_lost_pose_is_an_event_and_so_is_its_return(rig: Rig) -> None:  # noqa: F811
    """Odometry (the rig's): lost after cmd_timeout; the return says how long it was gone."""
    plant, node, clock, cfg = rig.plant, rig.node, rig.clock, rig.cfg
    go = np.full((3, 2), [2.0, -2.0])
    plant.poses()
    clock.now += 0.2  # 200 ms: not lost yet
    for i in (1, 2):
        node.odom(i, 0.0, 0.0, 0.0)
    plant.poses()
    assert not rig.events(EventKind.STALE_POSE)
    clock.now += 0.1  # robot 3: 300 ms without
    plant.poses()
    plant.step(go)
    assert node.last(3) == (0.0, 0.0) and node.last(1)[0] > 0
    (lost,) = rig.events(EventKind.STALE_POSE)
    assert lost.peer == 3 and "cmd_timeout); robot sent zero" in lost.detail
    clock.now += 0.05
    node.odom(3, 0.0, 0.0, 0.0)
    plant.poses()
    plant.step(go)
    assert node.last(3)[0] > 0
    (back,) = rig.events(EventKind.POSE_RETURNED)
    assert back.peer == 3 and back.detail.startswith("poses again after 0.350 s without")
    assert cfg.realtime.cmd_timeout == CMD_TIMEOUT
