"""swarm.env: PettingZoo's own API and seed tests, seeded episodes repeat bit for bit, its
tick is swarm sim's (a policy drives the same poses in both), and its reward's terms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from swarm.config.model import load_config
from swarm.env import COLLISION_PENALTY, BatchEnv, RewardView, default_reward, parallel_env
from swarm.law.policy import obs_size
from swarm.sim.run import simulate
from tests.conftest import CONFIGS


@pytest.mark.parametrize("name", ["policy", "two_leaders_realistic", "swarm12"])
def test_it_passes_pettingzoos_api_test(name: str):
    parallel_api_test(parallel_env(CONFIGS / f"{name}.toml"), num_cycles=60)


def test_it_passes_pettingzoos_seed_test_with_noise_and_jittered_starts():
    parallel_seed_test(lambda: parallel_env(CONFIGS / "two_leaders_realistic.toml",
                                            start_jitter=(10.0, 0.2)), num_cycles=60)


def _episode(env, seed: int, ticks: int) -> tuple[list[np.ndarray], list[float]]:
    """The observations and rewards of ``ticks`` ticks from reset(seed), with actions drawn
    from a generator seeded by ``seed``."""
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    seen, got = [np.stack(list(obs.values()))], []
    for _ in range(ticks):
        acts = {a: rng.uniform(-1, 1, 2) * env.limits for a in env.agents}
        obs, rew, _, _, _ = env.step(acts)
        seen.append(np.stack(list(obs.values())))
        got += list(rew.values())
    return seen, got


def test_seeded_episodes_repeat_bit_for_bit_and_other_seeds_differ():
    cfg = load_config(CONFIGS / "two_leaders_realistic.toml")
    env = parallel_env(cfg, start_jitter=(10.0, 0.2))
    first, r1 = _episode(env, 7, 40)
    _episode(env, 8, 10)  # an episode between: nothing carries over
    again, r2 = _episode(parallel_env(cfg, start_jitter=(10.0, 0.2)), 7, 40)
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))
    assert r1 == r2
    other, _ = _episode(env, 8, 40)
    assert not np.array_equal(first[0], other[0])  # other starts, other noise


def test_without_a_seed_the_first_episode_is_the_configs_run():
    cfg = load_config(CONFIGS / "two_leaders_realistic.toml")
    env = parallel_env(cfg)
    obs, _ = env.reset()
    seeded, _ = parallel_env(cfg).reset(seed=cfg.run.seed)
    assert all(np.array_equal(obs[a], seeded[a]) for a in obs)
    assert env.robots.truth.tolist() == [list(r.start) for r in sorted(cfg.robots,
                                                                        key=lambda r: r.id)]


def test_actions_are_clipped_to_the_wheel_limits():
    env = parallel_env(CONFIGS / "one_leader.toml")
    env.reset(seed=0)
    u_max, w_max = env.limits
    assert u_max == 3.5 * 20.0 and w_max == pytest.approx(2 * 70.0 / 16.0)
    assert env.action_space("robot_1").high.tolist() == [u_max, w_max]
    env.step({a: (1e6, 0.0) for a in env.agents})
    assert env.robots.applied[:, 0].tolist() == [u_max] * 3  # both wheels at their limit


def test_the_env_with_a_policy_drives_swarm_sims_poses_to_the_bit():
    """The shipped policy, acting in the env on the env's observations, gives every tick's
    poses of `swarm sim` running it as a controller: one observation, one step."""
    cfg = load_config(CONFIGS / "policy.toml")
    from swarm.law.controller import load_controller
    controller = load_controller(cfg.controller)
    assert controller is not None
    policy = controller.fn.__globals__["_policy"](controller.params)
    ref = simulate(cfg)
    env = parallel_env(cfg)
    env.reset()
    poses = [env.robots.truth.copy()]
    while env.agents:
        env.step({a: policy.act(env.observe_robot(i))
                  for i, a in enumerate(env.possible_agents)})
        poses.append(env.robots.truth.copy())
    np.testing.assert_array_equal(np.stack(poses), ref.poses)


def _view(cfg, truth, leader=(0.0, 0.0, 0.0)):
    return RewardView(cfg, 1, np.array(truth, dtype=float), np.array([leader]), (0, None, None))


def test_the_default_reward_is_zero_in_formation_on_the_leader_and_counts_collisions():
    cfg = load_config(CONFIGS / "policy.toml")
    r_d, h = cfg.potential.r_d, cfg.potential.r_d * math.sqrt(3) / 2
    triangle = [[0.0, 0.0, 0.0], [r_d, 0.0, 1.0], [r_d / 2, -h, 2.0]]
    assert default_reward(_view(cfg, triangle)) == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)
    # robot 1 off its leader by r_d / 2: its tracking error is 1/2, the others' unchanged
    got = default_reward(_view(cfg, triangle, leader=(0.0, r_d / 2, 0.0)))
    assert got == pytest.approx([-0.5, 0.0, 0.0], abs=1e-12)
    # robot 3 on robot 2 (30 cm, inside c = 35): both penalised, and their formation errors
    close = [[0.0, 0.0, 0.0], [r_d, 0.0, 0.0], [r_d, 30.0, 0.0]]
    r = default_reward(_view(cfg, close))
    e13 = ((math.hypot(r_d, 30.0) - r_d) / r_d) ** 2
    e23 = ((30.0 - r_d) / r_d) ** 2
    assert r == pytest.approx([-e13 / 2, -(e23 / 2 + COLLISION_PENALTY),
                               -((e13 + e23) / 2 + COLLISION_PENALTY)])


def test_a_reward_can_be_replaced():
    env = parallel_env(CONFIGS / "policy.toml",
                       reward=lambda v: [float(v.tick)] * len(v.leader_of))
    env.reset(seed=0)
    _, rew, _, _, _ = env.step({a: (0.0, 0.0) for a in env.agents})
    assert rew == {"robot_1": 1.0, "robot_2": 1.0, "robot_3": 1.0}


def test_episodes_are_truncated_at_the_runs_duration():
    cfg = load_config(CONFIGS / "policy.toml")
    env = parallel_env(cfg)
    env.reset(seed=0)
    for k in range(cfg.steps):
        assert env.agents
        _, _, term, trunc, _ = env.step({a: (0.0, 0.0) for a in env.agents})
        assert not any(term.values()) and all(trunc.values()) == (k == cfg.steps - 1)
    assert env.agents == []


def test_the_batched_form_steps_each_episode_as_the_per_robot_form_does():
    cfg = load_config(CONFIGS / "two_leaders_realistic.toml")
    many = BatchEnv(cfg, 3, start_jitter=(10.0, 0.2))
    obs = many.reset(seed=5)
    n, dim = len(cfg.robot_ids), obs_size(4)
    assert obs.shape == (3, n, dim)
    acts = np.random.default_rng(1).uniform(-1, 1, (20, 3, n, 2)) * many.limits
    singles = [parallel_env(cfg, start_jitter=(10.0, 0.2)) for _ in range(3)]
    firsts = [env.reset(seed=5 + j)[0] for j, env in enumerate(singles)]
    assert all(np.array_equal(obs[j], np.stack(list(firsts[j].values()))) for j in range(3))
    for k in range(20):
        obs, rew, done = many.step(acts[k])
        for j, env in enumerate(singles):
            o, r, _, _, _ = env.step(dict(zip(env.possible_agents, acts[k, j], strict=True)))
            assert np.array_equal(obs[j], np.stack(list(o.values())))
            assert rew[j].tolist() == list(r.values())
    assert not done
    assert not np.array_equal(obs[0], obs[1])  # other seeds, other episodes
