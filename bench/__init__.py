"""Runtime benchmark: real ``swarm up`` runs, each beside a bare-Zenoh baseline of the same run.

``python -m bench [--quick] [--only SECTIONS]`` (from the repository root): :mod:`bench.sections`
runs the sections through the one harness (:mod:`bench.harness`: a config run by a
:class:`~bench.harness.Side`, ``swarm up`` or the baseline :mod:`bench.bare`, and its variant);
:mod:`bench.measure` reads what a run says, :mod:`bench.results` holds every figure of the
JSON, :mod:`bench.targets` every target of the brief, :mod:`bench.report` prints them.
:mod:`bench.micro`, :mod:`bench.pyspy` and :mod:`bench.sim_speed` are per-call costs, py-spy
and ``swarm sim`` speed; ``bench/sweep_speed.py`` times ``swarm sweep`` on its own.

This package's ``__init__`` imports nothing, so a ``python -m bench.bare`` process stays bare.
"""
