"""A stand-in fleet of ROS 2 robots for the ROS 2 plant's tests and dry runs: Jazzy TurtleBot 3
Burgers on rmw_zenoh, written from their sources (:mod:`tests.fleet.turtlebot3`).

``python -m tests.fleet CONFIG`` plays the config's robots: a router per robot or one central
router, as ``[ros2] connect`` lists them (:mod:`tests.fleet.fleet`), each robot's
``turtlebot3_node`` a process of its own on ``--python`` (the robots' side's Zenoh; the tests
run it on eclipse-zenoh 1.6.2, what Jazzy's rmw_zenoh vendors: :mod:`tests.fleet.robot_env`).
Each robot of the config's ROS 2 plant (its virtual robots are the world's) starts where the
config puts it, its odometry from (0, 0, 0) there; with ``pose = "pose"`` it also streams its
true pose as motion capture would (PoseStamped at 100 Hz). Lines on stdin
inject faults into robot ID: ``stop ID`` (no more poses), ``jump ID DX`` (its pose shifted by
DX metres along x from now on), ``die ID`` (its node's session ends: its tokens vanish),
``revive ID`` (its node starts again, odometry from zero), ``drop ID S`` (no poses for S
seconds, then back — a motion-capture dropout — its end printed too); each is acknowledged
with the
monotonic time it took effect; ``zero ID`` is answered when robot ID is next sent zero
velocity. On SIGINT or SIGTERM it prints every robot's last command, its wire checks and
the final distances, and writes them, with every command received, to ``--report``.

Nothing here imports the package at import time: the robots' processes run on an
interpreter without the project.
"""
