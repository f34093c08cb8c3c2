"""Train the policy of configs/policy.toml: an evolution strategy over an MLP's weights, in numpy.

    python examples/train_policy.py configs/policy.toml -o configs/policy_weights.json

OpenAI-ES (Salimans et al. 2017, "Evolution strategies as a scalable alternative to
reinforcement learning", Algorithm 1 with antithetic pairs and centred ranks): each
generation draws ``--population`` / 2 perturbations ε of the weights θ, runs one episode of
``swarm.env`` (the config's run, its starts jittered, the same seed for every candidate of a
generation) for θ ± σε, and steps θ along the rank-weighted sum of the ε. The return is
:func:`swarm.env.default_reward` summed over robots and ticks. Episodes run on ``--workers``
processes. The forward pass here is numpy's on all robots at once (fast; training needs no
bit-exactness); the file it writes is run by :meth:`swarm.law.policy.Mlp.act`, in plain
floats, wherever the policy is deployed. ``docs/learning.md`` walks through it.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np

from swarm.config.model import ConfigError, load_config
from swarm.env import parallel_env
from swarm.law.policy import Mlp, obs_size

_ENV = None


def _shapes(n_in, hidden):
    sizes = [n_in, *hidden, 2]
    return [(sizes[i + 1], sizes[i]) for i in range(len(sizes) - 1)]


def _unpack(theta, shapes):
    """The (W, b) of each layer from the flat vector θ."""
    out, at = [], 0
    for rows, cols in shapes:
        w = theta[at:at + rows * cols].reshape(rows, cols)
        at += rows * cols
        out.append((w, theta[at:at + rows]))
        at += rows
    return out


def _episode(args):
    """The return of one episode with weights θ, from the reset of ``seed``."""
    theta, shapes, seed = args
    env, scale = _ENV
    layers = _unpack(theta, shapes)
    obs, _ = env.reset(seed=seed)
    total = 0.0
    while env.agents:
        x = np.stack([obs[a] for a in env.possible_agents])
        for w, b in layers:
            x = np.tanh(x @ w.T + b)
        act = x * scale
        obs, rewards, _, _, _ = env.step(dict(zip(env.possible_agents, act, strict=True)))
        total += sum(rewards.values())
    return total


def _start(config, jitter):
    global _ENV
    env = parallel_env(config, start_jitter=jitter)
    _ENV = env, np.array(env.limits) * 0.5


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", type=Path)
    ap.add_argument("-o", "--out", type=Path, required=True, help="the weights file (JSON)")
    ap.add_argument("--generations", type=int, default=60)
    ap.add_argument("--population", type=int, default=16, help="episodes per generation")
    ap.add_argument("--hidden", type=int, nargs="*", default=[8], help="hidden layer widths")
    ap.add_argument("--sigma", type=float, default=0.1, help="the perturbations' scale")
    ap.add_argument("--lr", type=float, default=0.05, help="the step size")
    ap.add_argument("--jitter", type=float, nargs=2, default=[20.0, 0.3],
                    help="the starts' jitter: length, angle (rad)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)

    try:
        cfg = load_config(a.config)
    except ConfigError as err:
        print("\n".join(f"error: {line}" for line in err.problems), file=sys.stderr)
        return 1
    env = parallel_env(cfg)
    k, scale = env.k, np.array(env.limits) * 0.5
    shapes = _shapes(obs_size(k), a.hidden)
    rng = np.random.default_rng(a.seed)
    theta = np.concatenate([np.concatenate([rng.normal(0, 1 / np.sqrt(c), r * c),
                                            np.zeros(r)]) for r, c in shapes])
    pairs = a.population // 2
    ranks = np.linspace(-0.5, 0.5, 2 * pairs)
    began = time.perf_counter()
    with Pool(a.workers, initializer=_start, initargs=(cfg, tuple(a.jitter))) as pool:
        for gen in range(a.generations):
            eps = rng.normal(size=(pairs, theta.size))
            seed = int(rng.integers(2**31))
            cands = np.concatenate([theta + a.sigma * eps, theta - a.sigma * eps])
            returns = np.array(pool.map(_episode, [(c, shapes, seed) for c in cands]))
            weight = np.empty(2 * pairs)
            weight[np.argsort(returns)] = ranks
            theta = theta + a.lr / (2 * pairs * a.sigma) * (
                (weight[:pairs] - weight[pairs:]) @ eps)
            if gen % 5 == 0 or gen == a.generations - 1:
                mean = pool.apply(_episode, ((theta, shapes, a.seed),))
                print(f"generation {gen:3d}: return {mean:9.1f} (candidates' best "
                      f"{returns.max():9.1f}), {time.perf_counter() - began:6.1f} s",
                      flush=True)
    layers = _unpack(theta, shapes)
    policy = Mlp(tuple((tuple(tuple(r) for r in w.tolist()), tuple(b.tolist()))
                       for w, b in layers), (float(scale[0]), float(scale[1])), k,
                 env.scale)
    a.out.write_text(json.dumps(policy.to_json(), indent=1) + "\n", encoding="utf-8")
    print(f"wrote {a.out}: {theta.size} weights, {time.perf_counter() - began:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
