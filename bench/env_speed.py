"""swarm.env's throughput: env-steps/s (one tick of one episode, every robot acting) of the
per-robot form (PettingZoo's ``ParallelEnv``, dictionaries) and the batched form
(:class:`swarm.env.BatchEnv`, arrays), at N = 3 (configs/policy.toml) and N = 12
(configs/swarm12.toml), with uniform random actions drawn beforehand, and of the per-robot
form stepping the shipped policy (examples/policy.py's MLP, plain floats).

    python -m bench.env_speed [--ticks 300] [--batch 8] [--json out.json]

Best of three, warm, in this process. Not part of ``python -m bench``'s sections.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from swarm.config.model import load_config
from swarm.env import BatchEnv, SwarmEnv, parallel_env
from swarm.law.policy import load_policy

from .harness import ROOT

CONFIGS = {3: ROOT / "configs" / "policy.toml", 12: ROOT / "configs" / "swarm12.toml"}


def _best(fn: Callable[[], int]) -> float:
    """The best of three of ``fn``'s env-steps (its return) per second."""
    rates = []
    for _ in range(3):
        t0 = time.perf_counter()
        steps = fn()
        rates.append(steps / (time.perf_counter() - t0))
    return max(rates)


def measure(ticks: int, batch: int) -> list[dict[str, float | int | str]]:
    """One row per form and N: env-steps/s and robot-steps/s."""
    rows: list[dict[str, float | int | str]] = []
    policy = load_policy(ROOT / "configs" / "policy_weights.json")
    for n, path in CONFIGS.items():
        cfg = load_config(path)
        env = parallel_env(cfg, neighbours=policy.neighbours)
        acts = np.random.default_rng(0).uniform(-1, 1, (ticks, batch, n, 2)) * env.limits

        def per_robot(env: SwarmEnv = env, acts: np.ndarray = acts) -> int:
            env.reset(seed=0)
            for k in range(ticks):
                env.step(dict(zip(env.possible_agents, acts[k, 0], strict=True)))
            return ticks

        def with_policy(env: SwarmEnv = env) -> int:
            env.reset(seed=0)
            for _ in range(ticks):
                env.step({a: policy.act(env.observe_robot(i))
                          for i, a in enumerate(env.possible_agents)})
            return ticks

        many = BatchEnv(cfg, batch, neighbours=policy.neighbours)

        def batched(many: BatchEnv = many, acts: np.ndarray = acts) -> int:
            many.reset(seed=0)
            for k in range(ticks):
                many.step(acts[k])
            return ticks * batch

        for form, fn in (("per-robot (ParallelEnv)", per_robot),
                         (f"batched (BatchEnv, {batch} envs)", batched),
                         ("per-robot, the shipped policy acting", with_policy)):
            rate = _best(fn)
            rows.append({"form": form, "N": n, "env_steps_per_s": round(rate, 1),
                         "robot_steps_per_s": round(rate * n, 1)})
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="swarm.env's env-steps/s")
    ap.add_argument("--ticks", type=int, default=300)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--json", type=Path, help="write the rows here")
    a = ap.parse_args(argv)
    rows = measure(a.ticks, a.batch)
    print(f"{'form':40s} {'N':>3s} {'env-steps/s':>12s} {'robot-steps/s':>14s}")
    for r in rows:
        print(f"{r['form']:40s} {r['N']:3d} {r['env_steps_per_s']:12,.0f} "
              f"{r['robot_steps_per_s']:14,.0f}")
    if a.json:
        a.json.write_text(json.dumps(rows, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
