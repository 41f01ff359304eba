"""The learner's PPO with the lean step of :mod:`lerp.envs.batch` against the same PPO on gymnasium's step.

Both sides run ``lerp.algorithms.ppo.train_ppo`` with the quick preset's PPO, the same seed and a learned
reward of the quick preset's shape (3 x 2x256), so they compute the same numbers (tested in
``tests/test_env_batch.py``); only the environments' step differs (``LERP_LEAN_STEP=0`` / ``1``). Measured
in alternating pairs, ``--pairs`` of them, after one untimed warm-up. Prints each side's steps/s and, last,
``ratio: X``: the median over pairs of lean / gymnasium.

    python benchmarks/ppo_lean.py [--task HalfCheetah-v5] [--steps 40960] [--pairs 3]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from lerp.algorithms.ppo import train_ppo
from lerp.config import PPOConfig
from lerp.envs import task_spaces
from lerp.rewards.model import RewardModel


def rate(task: str, steps: int, model: RewardModel, lean: bool) -> float:
    os.environ["LERP_LEAN_STEP"] = "1" if lean else "0"
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        train_ppo(task, PPOConfig(), steps, seed=0, out=Path(tmp), model=model, ctrl_cost=0.1, desc="bench")
        return steps / (time.perf_counter() - start)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--task", default="HalfCheetah-v5")
    ap.add_argument("--steps", type=int, default=40_960)
    ap.add_argument("--pairs", type=int, default=3)
    args = ap.parse_args()
    obs_space, act_space = task_spaces(args.task)
    d = obs_space.shape[0]
    model = RewardModel(d, act_space.shape[0], (256, 256), 3, False, np.zeros(d), np.ones(d))
    rate(args.task, 4096, model, lean=True)  # imports, first allocations
    gym_rates, lean_rates = [], []
    for _ in range(args.pairs):
        gym_rates.append(rate(args.task, args.steps, model, lean=False))
        lean_rates.append(rate(args.task, args.steps, model, lean=True))
    ratios = [b / a for a, b in zip(gym_rates, lean_rates, strict=True)]
    print(f"PPO, gymnasium's step: {', '.join(f'{r:.0f}' for r in gym_rates)} steps/s")
    print(f"PPO, lean step:        {', '.join(f'{r:.0f}' for r in lean_rates)} steps/s")
    print(f"pair ratios: {', '.join(f'{r:.3f}' for r in ratios)}")
    print(f"ratio: {float(np.median(ratios)):.3f}")


if __name__ == "__main__":
    main()
