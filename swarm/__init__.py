"""swarm: potential-function formation control with trajectory tracking, over Zenoh.

The core every role shares, in five rooms, each importing only the rooms below it (an
import-linter layers contract): :mod:`swarm.analysis` (the summary, Theorem 1's residuals,
the potential over arrays, realtime timing) → :mod:`swarm.sim` (``swarm sim``: the exact
per-robot loop and the compiled fast loop, the trajectory) → :mod:`swarm.law` (the paper's
equations for one robot, in plain floats) → :mod:`swarm.config` (the TOML config as strict
models, the start poses) → :mod:`swarm.wire` (messages, codec, keys, pose cells). No
``__init__`` here imports anything, so a process that needs only the keys and the cells
(the benchmark's bare baseline) loads neither pydantic nor numpy, and an agent no numpy.
"""

__version__ = "0.1.0"
