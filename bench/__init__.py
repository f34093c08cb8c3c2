"""Runtime benchmark: real ``swarm up`` runs, each beside a bare-Zenoh baseline of the same run.

``python -m bench [--quick] [--only SECTIONS]`` (from the repository root). Modules:

- :mod:`bench.__main__` — the command line and the sections, in order;
- :mod:`bench.sections` — the sections that start runs, each a config run by ``swarm up``,
  by the baseline and by their variants;
- :mod:`bench.harness` — the one harness: configs, starting and stopping either side,
  the observer session, what is done while a run goes;
- :mod:`bench.measure` — what a run says (tick rate, CPU, memory, latency, poses received);
- :mod:`bench.results` — every figure of the JSON, as data; :mod:`bench.report` prints it;
- :mod:`bench.targets` — every target of the brief, once;
- :mod:`bench.micro`, :mod:`bench.pyspy`, :mod:`bench.sim_speed` — per-call costs, py-spy,
  ``swarm sim`` speed (also alone: ``python -m bench.sim_speed``);
- :mod:`bench.bare` — the bare-Zenoh baseline process (its docstring says what it must not
  share with the product, and why); ``bench/sweep_speed.py`` times ``swarm sweep``.

This package's ``__init__`` imports nothing, so a ``python -m bench.bare`` process stays bare.
"""
