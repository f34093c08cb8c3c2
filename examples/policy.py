"""A learned policy as a controller: an MLP's weights from a file, run on each robot's inputs.

Each call builds the robot's observation with :func:`swarm.law.policy.observe` — the function
the training environment (:mod:`swarm.env`) observes with — and returns the network's (u, ω)
(:meth:`swarm.law.policy.Mlp.act`: plain floats and ``math.tanh``, exact on any CPU; no
numpy in the agent). ``weights`` is the weights file, relative to this file's directory (or
absolute); ``neighbours`` the observation's neighbour slots the config expects, which must be
the file's. ``swarm check`` loads the file and says, one line, what is wrong with it.
Trained by ``examples/train_policy.py``; ``docs/learning.md`` walks through it.
"""

from pathlib import Path

from swarm.law.policy import PolicyError, load_policy, observe

PARAMS = {"weights": "", "neighbours": 4}
"""weights: the JSON weights file; neighbours: the observation's neighbour slots (k)."""

_HERE = Path(__file__).resolve().parent
_LOADED = {}
"""Weights files read, by resolved path: each is read once per process."""


def _policy(params):
    path = (_HERE / params["weights"]).resolve()
    if path not in _LOADED:
        _LOADED[path] = load_policy(path)
    return _LOADED[path]


def check(params):
    """Raise ValueError("field: why") for weights that cannot run with these params."""
    if not params["weights"]:
        raise ValueError("weights: no weights file named")
    try:
        policy = _policy(params)
    except PolicyError as err:
        raise ValueError(f"weights: {err}") from None
    if policy.neighbours != params["neighbours"]:
        raise ValueError(f"neighbours: {params['neighbours']}, but {params['weights']} was "
                         f"trained on an observation of {policy.neighbours} neighbour slots")


def control(robot, neighbours, reference, params):
    """The policy's (u, ω) for this robot's observation."""
    policy = _policy(params)
    return policy.act(observe(robot, neighbours, reference, policy.neighbours, policy.scale))
