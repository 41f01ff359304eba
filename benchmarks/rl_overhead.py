"""PPO steps/s with the learned reward plugged in, against the same PPO on the ground truth.

Both sides use `lerp.rl.train_ppo` with the same PPO config and seed; the learned side adds the
reward ensemble (3 x 2x256, as in the quick preset) and its normalisation. Prints steps/s of each
and ``ratio: X`` (learned / ground truth) as its last line. Goal: ratio >= 0.95.

    python benchmarks/rl_overhead.py [--task HalfCheetah-v5] [--steps 40960]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from lerp.algorithms.ppo import make_venv, train_ppo
from lerp.config import PPOConfig
from lerp.envs import task_spaces
from lerp.rewards.model import RewardModel


def steps_per_second(task: str, steps: int, model: RewardModel | None) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        train_ppo(task, PPOConfig(), steps, seed=0, out=Path(tmp), model=model, ctrl_cost=0.1, desc="bench")
        return steps / (time.perf_counter() - start)


def env_steps_per_second(task: str, steps: int, model: RewardModel | None) -> float:
    """The wrapper alone: VecNormalize(RewardVecEnv(8 envs)) stepped with random actions, no PPO."""
    venv = make_venv(task, PPOConfig(), seed=0, model=model, ctrl_cost=0.1)
    venv.reset()
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, size=(steps // venv.num_envs, venv.num_envs) + venv.action_space.shape)
    start = time.perf_counter()
    for a in acts:
        venv.step(a.astype(np.float32))
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--task", default="HalfCheetah-v5")
    parser.add_argument("--steps", type=int, default=40_960)
    args = parser.parse_args()
    obs_space, act_space = task_spaces(args.task)
    d, a = obs_space.shape[0], act_space.shape[0]
    model = RewardModel(d, a, (256, 256), 3, False, np.zeros(d), np.ones(d))
    truth = steps_per_second(args.task, args.steps, None)
    learned = steps_per_second(args.task, args.steps, model)
    truth2 = steps_per_second(args.task, args.steps, None)  # bracket the learned run against drift
    truth = (truth + truth2) / 2
    env_truth = env_steps_per_second(args.task, 16_000, None)
    env_learned = env_steps_per_second(args.task, 16_000, model)
    print(f"environment steps alone, ground truth:   {env_truth:.0f} steps/s")
    print(f"environment steps alone, learned reward: {env_learned:.0f} steps/s "
          f"(wrapper ratio {env_learned / env_truth:.3f})")
    print(f"PPO on ground truth:    {truth:.0f} steps/s")
    print(f"PPO on learned reward:  {learned:.0f} steps/s")
    print(f"ratio: {learned / truth:.3f}")


if __name__ == "__main__":
    main()
