"""Noise-rollout throughput against the raw environment step rate.

Raw: one environment stepped in a plain loop with pre-drawn random actions (the cost of MuJoCo and
gymnasium alone). Rollouts: `lerp.rollouts.noise_rollouts` of a BC-sized policy (4 x 256 MLP) at
four noise levels. Prints steps/s of each and ``ratio: X`` (rollouts / raw) as its last line.
Goal: ratio >= 0.5.

    python benchmarks/rollouts.py [--task HalfCheetah-v5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from lerp.data.rollouts import noise_rollouts
from lerp.envs import make_env, task_spaces
from lerp.nets import mlp
from lerp.policies import BCPolicy


def raw_rate(task: str, steps: int) -> float:
    env = make_env(task)
    env.reset(seed=0)
    acts = np.random.default_rng(0).uniform(-1, 1, size=(steps,) + env.action_space.shape).astype(np.float32)
    start = time.perf_counter()
    for a in acts:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--task", default="HalfCheetah-v5")
    parser.add_argument("--episodes-per-level", type=int, default=4)
    args = parser.parse_args()
    torch.set_num_threads(1)
    obs_space, act_space = task_spaces(args.task)
    d, a = obs_space.shape[0], act_space.shape[0]
    policy = BCPolicy(mlp(d, (256,) * 4, a), np.zeros(d, np.float32), np.ones(d, np.float32), obs_space, act_space,
                      (256,) * 4)
    raw = raw_rate(args.task, 20_000)
    start = time.perf_counter()
    trajs = noise_rollouts(args.task, policy, [0.0, 0.25, 0.5, 0.75], args.episodes_per_level, seed=0)
    steps = sum(len(t) for t in trajs)
    rate = steps / (time.perf_counter() - start)
    raw = (raw + raw_rate(args.task, 20_000)) / 2
    print(f"raw environment:  {raw:.0f} steps/s")
    print(f"noise rollouts:   {rate:.0f} steps/s ({steps} steps)")
    print(f"ratio: {rate / raw:.3f}")


if __name__ == "__main__":
    main()
