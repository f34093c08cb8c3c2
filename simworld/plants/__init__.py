"""The world's plants, one interface (:class:`.base.Plant`), one module a variant: the
simulated robots (:mod:`.sim`), ROS 2 robots over rmw_zenoh (:mod:`.ros2`, each robot's
state a pure machine in :mod:`.real_robot`, when its pose is lost in :mod:`.pose_loss`), and
virtual robots beside real ones (:mod:`.mixed`). Nothing is imported here: a simulated run
loads nothing of ROS 2."""
