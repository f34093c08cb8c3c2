"""``swarm sweep``: the fast sim over a grid or list of config values and seeds.

Not a role: a tool on the pure core, beside the role packages (it imports none of them, nor
Zenoh). Modules: :mod:`~sweep.grid` (dotted paths, values, the points), :mod:`~sweep.figures`
(one point's run and its row), :mod:`~sweep.store` (the output directory, resumable),
:mod:`~sweep.engine` (local processes or a Dask cluster), :mod:`~sweep.plot`,
:mod:`~sweep.runner` (the whole sweep), :mod:`~sweep.cli` (the command).

This ``__init__`` imports nothing: the command's parser, a pool worker and a Dask worker
load only what they use (a worker no matplotlib).
"""
