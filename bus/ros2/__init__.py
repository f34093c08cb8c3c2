"""ROS 2 over Zenoh as rmw_zenoh speaks it, one module a job: the pure wire (:mod:`.wire`:
keys, names, tokens, GIDs, QoS, the attachment) and the messages (:mod:`.messages`: Jazzy's
types, CDR, hashes), neither of which loads Zenoh; the node and its sessions on the robots'
routers (:mod:`.node`); the graph they publish (:mod:`.graph`); whether each robot is ready
to be driven (:mod:`.preflight`); the guard process that stops them when the bridge dies
(:mod:`.guard`). Nothing is imported here, so importing the wire loads no session."""
