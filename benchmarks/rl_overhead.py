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

from lerp.config import PPOConfig
from lerp.reward import RewardModel
from lerp.rl import make_venv, train_ppo
from lerp.tasks import get_task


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
    spec = get_task(args.task)
    model = RewardModel(spec.obs_dim, spec.act_dim, (256, 256), 3, False,
                        np.zeros(spec.obs_dim), np.ones(spec.obs_dim))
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
