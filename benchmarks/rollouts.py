"""Noise-rollout throughput against the raw environment step rate.

Raw: one environment stepped in a plain loop with pre-drawn random actions (the cost of MuJoCo and
gymnasium alone). Rollouts: `lerp.rollouts.noise_rollouts` of a BC-sized policy (4 x 256 MLP) at
four noise levels, with gymnasium's own step (``LERP_LEAN_STEP=0``) and with the family's lean step
(:mod:`lerp.envs.batch`, the default where a task has one), alternately, ``--repeats`` times. Prints steps/s
of each and ``ratio: X`` (median of the lean rollouts' rates / raw) as its last line. Goal: >= 0.8.

    python benchmarks/rollouts.py [--task HalfCheetah-v5]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import torch

from lerp.data.rollouts import collect, noise_rollouts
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
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)
    obs_space, act_space = task_spaces(args.task)
    d, a = obs_space.shape[0], act_space.shape[0]
    policy = BCPolicy(mlp(d, (256,) * 4, a), np.zeros(d, np.float32), np.ones(d, np.float32), obs_space, act_space,
                      (256,) * 4)
    collect(args.task, policy, min(100, 4 * args.episodes_per_level), seed=0, max_steps=1, batch=100)  # make the envs
    raw = [raw_rate(args.task, 20_000)]
    rates: dict[str, list[float]] = {"gymnasium step": [], "lean step": []}
    for _ in range(args.repeats):
        for name, flag in (("gymnasium step", "0"), ("lean step", "1")):
            os.environ["LERP_LEAN_STEP"] = flag
            start = time.perf_counter()
            trajs = noise_rollouts(args.task, policy, [0.0, 0.25, 0.5, 0.75], args.episodes_per_level, seed=0)
            rates[name].append(sum(len(t) for t in trajs) / (time.perf_counter() - start))
        raw.append(raw_rate(args.task, 20_000))
    base = float(np.median(raw))
    print(f"raw environment:  {base:.0f} steps/s (median of {len(raw)})")
    for name, r in rates.items():
        print(f"noise rollouts, {name}: {np.median(r):.0f} steps/s (ratio {np.median(r) / base:.3f}; "
              f"runs {', '.join(f'{x:.0f}' for x in r)})")
    print(f"ratio: {np.median(rates['lean step']) / base:.3f}")


if __name__ == "__main__":
    main()
