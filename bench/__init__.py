"""Runtime benchmark: real ``swarm up`` runs, each beside a bare-Zenoh baseline of the same run.

``python -m bench [--quick] [--only micro,lockstep,realtime,density,profile]`` (from the
repository root). Modules:

- :mod:`bench.__main__` — the command line: which sections, how long, where the JSON goes;
- :mod:`bench.sections` — the sections (lockstep, realtime, density, profile) as pairs of runs;
- :mod:`bench.micro` — per-call costs in one process, and the memory of bare interpreters;
- :mod:`bench.harness` — generated configs, starting and stopping ``swarm up`` and the bare
  processes, the observer session, what is done while a run goes (:class:`~bench.harness.Hooks`);
- :mod:`bench.measure` — tick rate from the clock, CPU per tick, memory, state -> cmd latency;
- :mod:`bench.analysis` — what a run's trajectory and messages say (neighbourhood, pose
  messages per tick, tick anatomy);
- :mod:`bench.pyspy` — py-spy recordings and their summaries (when py-spy is installed);
- :mod:`bench.targets` — every target of the brief, once, as data;
- :mod:`bench.report` — the printed tables and the JSON file;
- :mod:`bench.bare` and :mod:`bench.plan` — the bare-Zenoh baseline process and the plan of
  a run it reads (standard library and Zenoh only: no pydantic, no numpy).

``bench/sim_speed.py`` (``swarm sim`` speed) is a separate script, not part of this benchmark.
This package's ``__init__`` imports nothing, so a ``python -m bench.bare`` process stays bare.
"""
