"""The ROS 2 plant's per-robot state machine, transition by transition: why a robot is held
(one :class:`Hold`), what it is sent, and the notes (events) each transition makes."""

from __future__ import annotations

from simworld.plants.real_robot import Hold, Limits, RealRobot
from swarm.config.ros2 import OnForeign
from swarm.wire.messages import EventKind

LIMITS = Limits(v_max=22.0, w_max=2.75, slack=0.2, unit="cm")
"""A Burger in centimetres: 22 cm/s, 2.75 rad/s."""


def test_a_robot_is_held_until_its_first_pose_then_driven() -> None:
    r = RealRobot(1)
    assert r.held is Hold.NO_POSE and r.command(0.1, 0.2) == (0.0, 0.0) and r.driven == 0
    assert r.take((0.0, 0.0, 0.0), 10.0, LIMITS) is None
    assert r.held is None and r.command(0.1, 0.2) == (0.1, 0.2) and r.driven == 1


def test_a_jump_holds_it_for_good_and_its_poses_are_no_longer_taken() -> None:
    r = RealRobot(1)
    r.take((0.0, 0.0, 0.0), 10.0, LIMITS)
    assert r.take((5.0, 0.0, 0.0), 10.1, LIMITS) is None  # 5 cm in 0.1 s: within 22 * 0.3
    note = r.take((50.0, 0.0, 0.0), 10.12, LIMITS)  # 45 cm in 20 ms
    assert note is not None and note.kind is EventKind.POSE_JUMP
    assert note.detail.startswith("moved 45 cm and turned 0.000 rad in 0.020 s")
    assert r.held is Hold.JUMPED and r.pose == (5.0, 0.0, 0.0)
    assert r.take((5.0, 0.0, 0.0), 11.0, LIMITS) is None and r.taken == 10.1  # not taken
    assert r.command(1.0, 1.0) == (0.0, 0.0)


def test_a_lost_pose_holds_it_until_one_arrives() -> None:
    r = RealRobot(1)
    r.take((0.0, 0.0, 0.0), 10.0, LIMITS)
    assert r.age(0.4, 0.5, 10.0, "cmd_timeout") is None
    lost = r.age(0.6, 0.5, 10.0, "cmd_timeout")
    assert lost is not None and lost.kind is EventKind.STALE_POSE and r.held is Hold.STALE
    assert r.age(0.7, 0.5, 10.0, "cmd_timeout") is None  # said once
    back = r.age(0.0, 0.5, 12.0, "cmd_timeout")
    assert back is not None and back.kind is EventKind.POSE_RETURNED
    assert back.detail.startswith("poses again after 2.000 s") and r.held is None


def test_a_vanished_graph_holds_it_until_back_and_a_new_session_for_good() -> None:
    r = RealRobot(2, pose_sessions={"aa01"})
    r.take((0.0, 0.0, 0.0), 10.0, LIMITS)
    (gone,) = r.graph("/robot2/odom has no publisher", None, 1.5, "/robot2/odom", set(), True)
    assert gone.kind is EventKind.ROS2_GRAPH and r.held is Hold.GONE and r.gone_at == 1.5
    assert r.graph("/robot2/odom has no publisher", None, 1.6, "/robot2/odom", set(), True) == []
    (back,) = r.graph(None, None, 2.0, "/robot2/odom", {"aa01"}, True)
    assert back.detail.startswith("back: ") and r.held is None
    gone, again = r.graph(None, "/robot2/odom's publisher of /robot2/n went", 3.0,
                          "/robot2/odom", {"cc03"}, True)  # gone and back in one look
    assert again.detail.startswith("back, but /robot2/odom comes from a new session")
    assert r.held is Hold.RESTARTED and r.command(1.0, 1.0) == (0.0, 0.0)
    assert r.account(0.05, 100).endswith("; stopped after its node restarted")


def test_a_new_session_is_no_restart_in_a_shared_frame() -> None:
    r = RealRobot(2, pose_sessions={"aa01"})
    r.graph("x", None, 1.0, "/robot2/pose", set(), False)
    (back,) = r.graph(None, None, 2.0, "/robot2/pose", {"cc03"}, False)
    assert back.detail.startswith("back: ") and r.pose_sessions == {"aa01", "cc03"}


def test_a_foreign_publisher_takes_it_over_above_every_other_hold() -> None:
    r = RealRobot(1)
    r.take((0.0, 0.0, 0.0), 10.0, LIMITS)
    (came,) = r.foreign({"/teleop"}, "/robot1/cmd_vel", 2.0)
    assert came.kind is EventKind.FOREIGN_DRIVER and r.held is Hold.TAKEN_OVER
    assert r.command(1.0, 1.0) is None and r.driven == 0  # nothing, not even a zero
    assert r.take((30.0, 0.0, 0.0), 10.1, LIMITS) is None  # a person's speed: no jump
    r.age(1.0, 0.5, 10.1, "cmd_timeout")
    assert r.held is Hold.TAKEN_OVER  # lost, but still the person's
    assert r.foreign({"/teleop"}, "/robot1/cmd_vel", 2.5) == []
    (went,) = r.foreign(set(), "/robot1/cmd_vel", 3.0)
    assert went.detail == ("/teleop no longer publishes on /robot1/cmd_vel (since t = 2.00 s); "
                           "handed back to the swarm")
    assert r.held is Hold.STALE
    r.age(0.0, 0.5, 11.0, "cmd_timeout")
    assert r.held is None
    r.foreign({"/teleop"}, "/robot1/cmd_vel", 4.0)
    assert r.account(0.05, 100) == ("never driven; also driven by /teleop from t = 2.00 s to "
                                    "3.00 s, /teleop from t = 4.00 s")


def test_with_stop_or_shared_a_foreign_publisher_holds_nothing() -> None:
    for policy, said in ((OnForeign.STOP, 'the run stops (on_foreign = "stop")'),
                         (None, "sharing intended ([ros2] shared): still driven")):
        r = RealRobot(1, on_foreign=policy)
        r.take((0.0, 0.0, 0.0), 10.0, LIMITS)
        (came,) = r.foreign({"/other"}, "/robot1/cmd_vel", 1.0)
        assert came.detail == f"/other publishes on /robot1/cmd_vel: {said}"
        assert r.held is None and r.command(1.0, 2.0) == (1.0, 2.0)
