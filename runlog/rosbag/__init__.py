"""ROS 2 bags of a run."""
