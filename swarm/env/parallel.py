"""A PettingZoo ``ParallelEnv`` over the per-robot sim: one agent per robot of a config.

Each tick is ``swarm sim --exact``'s (:func:`swarm.sim.run.simulate_exact`): every robot is
given its sensed pose (``[realism]`` noise when on), the neighbours within R_s in id order
(:func:`swarm.law.controller.within`) and its leader's reference; the agent's (u, ω) goes
where a controller's does in :func:`swarm.law.control.control_step` — the safety filter, then
the inverse of eq. (2) —, the world's :class:`swarm.sim.robots.Robots` moves the robots and
:func:`swarm.sim.references.leader_references` gives the virtual leaders' references on their
paths, as both sims have them. An agent observes
:func:`swarm.law.policy.observe` of those inputs, so a policy trained here and deployed by
``examples/policy.py`` sees the same vector, and drives the same poses to the bit.

The reward is :func:`default_reward` unless ``reward=`` replaces it. An episode is the
config's run: ``reset(seed=s)`` sets ``run.seed`` (the realism draws) to s and, with
``start_jitter``, moves the starts by a seeded draw; it is truncated at ``run.duration``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, ClassVar, NamedTuple

import numpy as np
from numpy.typing import NDArray

try:
    from gymnasium import spaces
    from pettingzoo import ParallelEnv
except ModuleNotFoundError as err:  # the learn extra is not installed
    raise ModuleNotFoundError(f"swarm.env needs pettingzoo and gymnasium ({err}): pip "
                              "install -e '.[learn]'") from None

from swarm.config.model import Config, load_config
from swarm.law.control import Reference, safe_command, wheel_command
from swarm.law.controller import Robot, within
from swarm.law.params import LawParams
from swarm.law.policy import obs_size, observe
from swarm.sim.references import leader_references
from swarm.sim.robots import Robots

__all__ = ["COLLISION_PENALTY", "RewardView", "SwarmEnv", "default_reward", "parallel_env"]

F64 = NDArray[np.float64]

COLLISION_PENALTY = 10.0
"""What :func:`default_reward` takes from a robot for each tick it is within c of another."""


class RewardView(NamedTuple):
    """What a reward is computed from, after a tick: the config, the tick reached, the true
    poses (N, 3) in id order, the leaders' poses (M, 3), and each robot's leader row (or
    None)."""

    cfg: Config
    tick: int
    truth: F64
    leaders: F64
    leader_of: tuple[int | None, ...]


Reward = Callable[[RewardView], Sequence[float]]
"""A reward function: one float per robot, in id order."""


def default_reward(view: RewardView) -> list[float]:
    """Robot i's reward for a tick: minus its formation error, its tracking error and the
    collision penalty, from the true poses.

    The formation error is the mean over the robots within R_s of ((d_ij - r_d) / r_d)²
    (the paper's formation: every neighbour at r_d, eqs. (28)-(29)); the tracking error
    |E_p| / r_d of eq. (16) for a follower; :data:`COLLISION_PENALTY` if some d_ij <= c.
    """
    p = view.cfg.potential
    xy = view.truth[:, :2]
    d = np.sqrt(((xy[:, None, :] - xy[None, :, :]) ** 2).sum(axis=-1))
    np.fill_diagonal(d, np.inf)
    out = []
    for i, row in enumerate(view.leader_of):
        near = d[i] < p.R_s
        form = float(np.mean(((d[i, near] - p.r_d) / p.r_d) ** 2)) if near.any() else 0.0
        track = 0.0 if row is None else math.hypot(
            *(view.leaders[row, :2] - view.truth[i, :2]).tolist()) / p.r_d
        hit = COLLISION_PENALTY if (d[i] <= p.c).any() else 0.0
        out.append(-(form + track + hit))
    return out


class SwarmEnv(ParallelEnv):  # type: ignore[misc]  # pettingzoo ships no type hints
    """The robots of a config as agents ``robot_<id>``; see the module's docstring and
    ``docs/learning.md`` for the observation layout, the action and the reward."""

    metadata: ClassVar[dict[str, Any]] = {"name": "swarm_v0", "render_modes": []}

    def __init__(self, config: Config | str | Path, *, neighbours: int | None = None,
                 reward: Reward = default_reward,
                 start_jitter: tuple[float, float] = (0.0, 0.0)) -> None:
        cfg = config if isinstance(config, Config) else load_config(Path(config))
        self.cfg = cfg
        self.k = _neighbours(cfg) if neighbours is None else neighbours
        self.scale = cfg.potential.r_d
        self.reward_fn = reward
        self.start_jitter = start_jitter
        self.render_mode = None
        self.ids = cfg.robot_ids
        self.possible_agents = [f"robot_{i}" for i in self.ids]
        self.agents: list[str] = []
        lvs = sorted(cfg.leaders, key=lambda lv: lv.id)
        rows = {lv.follower: k for k, lv in enumerate(lvs)}
        self.leader_of = tuple(rows.get(i) for i in self.ids)
        body = LawParams.of(cfg).body
        u_max = body.r * body.max_wheel_speed
        self.limits = (u_max, 2.0 * u_max / body.L)
        """|u| and |ω| an action may have: one wheel at its limit, or both."""
        self._seed = cfg.run.seed
        self._rng: np.random.Generator | None = None

    @functools.cache  # noqa: B019  (the env lives as long as its spaces: PettingZoo's own way)
    def observation_space(self, agent: str) -> spaces.Box:
        return spaces.Box(-np.inf, np.inf, (obs_size(self.k),), np.float64)

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Box:
        lim = np.array(self.limits)
        return spaces.Box(-lim, lim, (2,), np.float64)

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, F64], dict[str, dict[str, Any]]]:
        """The episode's first observations: the config's run with ``run.seed`` = ``seed``
        (without one, the next of a generator the last seed started; the config's seed at
        first) and its starts moved by up to ``start_jitter`` (length, rad)."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
            run_seed = seed
        elif self._rng is None:
            self._rng = np.random.default_rng(self._seed)
            run_seed = self._seed
        else:
            run_seed = int(self._rng.integers(2**31))
        self.episode = _episode(self.cfg, run_seed, self._rng, self.start_jitter)
        self.law = LawParams.of(self.episode)
        self.robots = Robots(self.episode, self.law)
        self.references = leader_references(self.episode)
        self.lead, self.lu, self.lw = (a[0] for a in self.references)
        self.sensed = self.robots.sensed()
        self.agents = list(self.possible_agents)
        return self._observations(), {a: {} for a in self.agents}

    def step(self, actions: dict[str, Any]) -> tuple[dict[str, F64], dict[str, float],
                                                     dict[str, bool], dict[str, bool],
                                                     dict[str, dict[str, Any]]]:
        """One tick with each robot's (u, ω) (a robot without an action is given (0, 0))."""
        agents = self.agents
        rewards = self.tick([actions.get(a, (0.0, 0.0)) for a in self.possible_agents])
        done = self.robots.tick >= self.cfg.steps
        obs = self._observations()
        self.agents = [] if done else list(agents)
        return (obs, {a: float(r) for a, r in zip(self.possible_agents, rewards, strict=True)
                      if a in agents},
                {a: False for a in agents}, {a: done for a in agents}, {a: {} for a in agents})

    def tick(self, actions: Sequence[Sequence[float]]) -> list[float]:
        """One tick with (u, ω) per robot in id order, each clipped to :attr:`limits`, as
        a controller's goes in :func:`swarm.law.control.control_step` (the safety filter,
        then wheel speeds): the rewards, in id order."""
        n = len(self.ids)
        wl, wr = np.empty(n), np.empty(n)
        q = self.sensed.tolist()
        for i, a in enumerate(actions):
            u = min(max(float(a[0]), -self.limits[0]), self.limits[0])
            omega = min(max(float(a[1]), -self.limits[1]), self.limits[1])
            peers = q[:i] + q[i + 1:]
            u, omega, _ = safe_command(u, omega, (q[i][0], q[i][1], q[i][2]), peers, self.law)
            wl[i], wr[i] = wheel_command(u, omega, self.law.body)
        self.robots.step(wl, wr)
        k = self.robots.tick
        self.lead, self.lu, self.lw = (a[k] for a in self.references)
        self.sensed = self.robots.sensed()
        return [float(r) for r in self.reward_fn(RewardView(
            self.episode, self.robots.tick, self.robots.truth, self.lead, self.leader_of))]

    def observe_robot(self, i: int) -> list[float]:
        """Robot row ``i``'s observation at this tick, as plain floats."""
        tick = self.robots.tick
        q = self.sensed.tolist()
        pose = (q[i][0], q[i][1], q[i][2])
        ids = self.ids[:i] + self.ids[i + 1:]
        _, nbrs, _ = within(pose, ids, q[:i] + q[i + 1:], self.law.field)
        row = self.leader_of[i]
        ref = None
        if row is not None:
            x, y, th = self.lead[row].tolist()
            ref = Reference(x, y, th, float(self.lu[row]), float(self.lw[row]))
        robot = Robot(self.ids[i], tick, tick * self.cfg.run.dt, *pose)
        return observe(robot, nbrs, ref, self.k, self.scale)

    def _observations(self) -> dict[str, F64]:
        return {a: np.array(self.observe_robot(i))
                for i, a in enumerate(self.possible_agents)}

    def render(self) -> None:
        """No rendering: ``swarm log plot`` and Foxglove draw runs."""

    def close(self) -> None:
        """Nothing to release."""


def _neighbours(cfg: Config) -> int:
    """The neighbour slots a config's policy controller observes (its
    ``[controller.params] neighbours``), else 4."""
    if cfg.controller is not None and isinstance(cfg.controller.params.get("neighbours"), int):
        return int(cfg.controller.params["neighbours"])
    return 4


def _episode(cfg: Config, seed: int, rng: np.random.Generator,
             jitter: tuple[float, float]) -> Config:
    """``cfg`` with ``run.seed`` = ``seed`` and each start moved by a uniform draw of up to
    ``jitter`` = (length, angle)."""
    robots = cfg.robots
    if jitter != (0.0, 0.0):
        moves = rng.uniform(-1.0, 1.0, (len(robots), 3)) * [jitter[0], jitter[0], jitter[1]]
        robots = [r.model_copy(update={"start": tuple(
            (np.array(r.start) + m).tolist())}) for r, m in zip(robots, moves, strict=True)]
    return cfg.model_copy(update={"run": cfg.run.model_copy(update={"seed": seed}),
                                  "robots": robots})


def parallel_env(config: Config | str | Path, **options: Any) -> SwarmEnv:
    """The environment of ``config`` (a path or a loaded :class:`Config`), as PettingZoo's
    own ``parallel_env`` constructors make theirs; ``options``: :class:`SwarmEnv`'s."""
    return SwarmEnv(config, **options)
