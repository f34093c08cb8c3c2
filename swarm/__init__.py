"""swarm: potential-function formation control with trajectory tracking, over Zenoh.

The core every role shares: configuration (:mod:`swarm.config`), messages, codec and keys
(:mod:`swarm.messages`, :mod:`swarm.codec`, :mod:`swarm.keys`), the pose cells
(:mod:`swarm.cells`), the mathematics of the potential and the kinematics, the
single-process simulator. This ``__init__`` imports nothing, so a process that needs only
the keys and the cells (the benchmark's bare baseline) loads neither pydantic nor numpy.
"""

__version__ = "0.1.0"
