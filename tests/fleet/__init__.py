"""A stand-in fleet of ROS 2 robots for the ROS 2 plant's tests and dry runs.

``python -m tests.fleet CONFIG`` plays the config's robots as TurtleBots on their own Zenoh
router, speaking ROS 2 through ROBOTIS's zenoh-ros2-sdk — an implementation of rmw_zenoh
independent of the bridge's (:mod:`bus.ros2`): it subscribes to each robot's ``cmd_vel``,
integrates the unicycle at 100 Hz with a first-order actuation lag, and publishes each
robot's ``odom`` at 50 Hz (or ``pose`` at 100 Hz, as motion capture). Like a robot without a
command timeout it holds the last velocity it was sent forever, so whatever stops it is the
bridge's doing.

It places each robot at its config start (mapped to metres by ``[ros2]``: ``origin`` for a
shared frame; odometry from each robot's start for ``frame = "start"``). Lines on stdin
inject faults: ``stop ID`` (no more poses of robot ID), ``drop ID S`` (none for S seconds,
then back — a motion-capture dropout — and its end printed too), ``jump ID DX`` (its published pose
shifted by DX metres along x from now on); each is acknowledged on stdout with the
monotonic time it took effect; ``zero ID`` is answered when robot ID is next sent zero
velocity. On SIGINT or SIGTERM it prints the last command of every
robot and the final distances, and writes them, with every command received, to
``--report``.
"""

from .fleet import main

__all__ = ["main"]
