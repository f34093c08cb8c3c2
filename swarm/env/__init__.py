"""The door in for learning: the robots of a config as a PettingZoo ``ParallelEnv``.

``swarm.env.parallel_env(config, **options)`` makes it, as PettingZoo's own environments are
made (:mod:`swarm.env.parallel`), and :class:`BatchEnv` many of them in one call for
training (:mod:`swarm.env.batch`); ``docs/learning.md`` walks from it to a trained policy
running as one process per robot. Loaded only by what learns: pettingzoo and gymnasium are
the ``learn`` extra, and an agent process imports nothing of this.
"""

from swarm.env.batch import BatchEnv
from swarm.env.parallel import COLLISION_PENALTY, RewardView, SwarmEnv, default_reward, parallel_env

__all__ = ["COLLISION_PENALTY", "BatchEnv", "RewardView", "SwarmEnv", "default_reward",
           "parallel_env"]
