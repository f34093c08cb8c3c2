"""Virtual robots beside real ones: :class:`simworld.plants.mixed.MixedPlant` on a real Role
over the loopback bus, its ROS 2 robots a :class:`simworld.plants.ros2.Ros2Plant` on the
stand-in node of ``test_ros2`` (CDR through rosbags), with a clock the test moves."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bus.role import Role
from bus.testing import LoopbackBus
from simworld.plants.mixed import MixedPlant, virtual_config
from simworld.plants.ros2 import Ros2Plant
from simworld.plants.sim import SimPlant
from swarm.config.model import Config, load_config
from swarm.config.ros2 import PlantKind
from swarm.law.wheels import wheels_to_unicycle
from swarm.wire.codec import decode as decode_msg
from swarm.wire.keys import Keys
from swarm.wire.messages import Event, EventKind

from .test_ros2 import _Clock, _Node

MIXED = Path(__file__).resolve().parents[3] / "configs" / "turtlebots_plus_virtual.toml"
REAL, VIRTUAL = [1, 2, 3], list(range(4, 13))


def _plant(cfg: Config, clock: _Clock | None = None) -> tuple[MixedPlant, _Node, LoopbackBus]:
    node, bus = _Node(), LoopbackBus()
    role = Role("world", 0, cfg, Keys("t"), bus.link("world"))
    real = Ros2Plant(role, node, clock=clock or _Clock())  # type: ignore[arg-type]
    for i in real.ids:
        node.turtlebot(i)  # a Jazzy turtlebot3_node's graph: its robot is ready
        node.odom(i, 0.0, 0.0, 0.0)  # each odometry begins at its start (frame = "start")
    assert real.preflight(0.0, lambda: False) == []
    real.start(guard=False)
    return MixedPlant(cfg, real), node, bus


def test_the_config_says_which_robots_are_real() -> None:
    cfg = load_config(MIXED)
    assert cfg.robot_ids_on(PlantKind.ROS2) == REAL
    assert cfg.robot_ids_on(PlantKind.SIM) == VIRTUAL
    assert virtual_config(cfg).robot_ids == VIRTUAL


def test_rows_come_from_the_plant_of_each_robot() -> None:
    cfg = load_config(MIXED)
    plant, node, _ = _plant(cfg)
    alone = SimPlant(cfg)  # every robot simulated: the virtual rows must be its rows
    starts = np.array([rc.start for rc in sorted(cfg.robots, key=lambda rc: rc.id)])
    np.testing.assert_allclose(plant.poses(), starts, atol=1e-9)
    rng = np.random.default_rng(3)
    for _ in range(5):
        wheels = rng.uniform(-6.0, 6.0, (len(cfg.robots), 2))
        plant.step(wheels)
        alone.step(wheels)
        got = plant.poses()
        np.testing.assert_array_equal(got[3:], alone.poses()[3:])
        # The real robots are where their odometry says (it has not moved here), and were
        # sent eq. (2) of their own rows' wheels, nothing for the virtual ones.
        np.testing.assert_allclose(got[:3], starts[:3], atol=1e-9)
        m = cfg.robot
        for row, i in enumerate(REAL):
            wl, wr = np.clip(wheels[row], -m.max_wheel_speed, m.max_wheel_speed)
            u, omega = wheels_to_unicycle(wl, wr, m.wheel_radius, m.axle_length)
            assert node.last(i) == pytest.approx((0.01 * u, omega))
    assert {topic for topic, _, _ in node.sent} == {f"/robot{i}/cmd_vel" for i in REAL}


def test_the_log_names_every_robots_plant() -> None:
    cfg = load_config(MIXED)
    plant, _, bus = _plant(cfg)
    plant.poses()
    key = Keys("t").event("world", 0)
    events = [decode_msg(Event, p, k) for k, p in bus.puts if k == key]
    plants = {e.peer: e.detail for e in events if e.kind is EventKind.PLANT}
    assert sorted(plants) == REAL + VIRTUAL
    assert all(plants[i].startswith("ros2 router ") for i in REAL)
    assert all(plants[i].startswith("sim: virtual robot") for i in VIRTUAL)


def test_realism_acts_on_the_virtual_robots_and_truth_covers_all() -> None:
    cfg = load_config(MIXED).model_copy(update={"realism": load_config(MIXED).realism
                                                .model_copy(update={"pose_sigma": 2.0})})
    plant, _, _ = _plant(cfg)
    told = plant.poses()
    truth = plant.truth()
    assert [p.id for p in truth] == REAL + VIRTUAL
    true_xy = np.array([[p.x, p.y] for p in truth])
    assert np.all(np.abs(told[3:, :2] - true_xy[3:]) > 0)  # the virtual robots are told noise
    np.testing.assert_array_equal(told[:3, :2], true_xy[:3])  # a real one's truth is its reading


def test_a_held_real_robots_truth_is_the_zero_it_was_sent() -> None:
    cfg = load_config(MIXED).model_copy(update={"realism": load_config(MIXED).realism
                                                .model_copy(update={"pose_sigma": 2.0})})
    clock = _Clock()
    plant, node, _ = _plant(cfg, clock)
    plant.poses()
    clock.now += cfg.realtime.cmd_timeout + 0.01
    node.odom(1, 0.0, 0.0, 0.0)
    node.odom(2, 0.0, 0.0, 0.0)  # robot 3's odometry stops: the plant holds it
    plant.poses()
    plant.step(np.full((len(cfg.robots), 2), [2.0, 1.0]))
    sent = {i: node.last(i) for i in REAL}
    truth = {p.id: p for p in plant.truth()}
    assert sent[3] == (0.0, 0.0) and sent[1][0] > 0
    assert (truth[3].u, truth[3].omega) == (0.0, 0.0)  # not eq. (2) of the wheels it was given
    for i in (1, 2):  # the driven ones: what they were sent, in config units
        assert (truth[i].u * cfg.ros2.metres_per_unit, truth[i].omega) == pytest.approx(sent[i])
