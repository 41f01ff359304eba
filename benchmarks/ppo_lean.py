"""The learner's PPO with the lean step of :mod:`lerp.envs.batch` and the lean forward pass of
:class:`lerp.nets.actor_critic.MlpActorCritic`, against the same PPO on gymnasium's step with SB3's ``MlpPolicy``.

Every side runs ``lerp.algorithms.ppo.train_ppo`` with the quick preset's PPO, the same seed and a learned
reward of the quick preset's shape (3 x 2x256), so all compute the same numbers (tested in
``tests/test_env_batch.py``); only the environments' step (``LERP_LEAN_STEP=0`` / ``1``) and the policy's
forward pass differ. Three sides in turn, ``--pairs`` rounds, after one untimed warm-up. Prints each side's
steps/s and, last, ``ratio: X``: the median over rounds of (lean step and forward) / (gymnasium and SB3).

    python benchmarks/ppo_lean.py [--task HalfCheetah-v5] [--steps 40960] [--pairs 3]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

import lerp.algorithms.ppo as ppo_module
from lerp.algorithms.ppo import train_ppo
from lerp.config import PPOConfig
from lerp.envs import task_spaces
from lerp.nets import sb3_policy_for
from lerp.rewards.model import RewardModel

SIDES = {"gymnasium step, SB3 MlpPolicy": (False, False), "lean step, SB3 MlpPolicy": (True, False),
         "lean step, lean forward": (True, True)}


def rate(task: str, steps: int, model: RewardModel, lean: bool, forward: bool = True) -> float:
    os.environ["LERP_LEAN_STEP"] = "1" if lean else "0"
    ppo_module.sb3_policy_for = sb3_policy_for if forward else (lambda space: "MlpPolicy")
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
    rates: dict[str, list[float]] = {name: [] for name in SIDES}
    for _ in range(args.pairs):
        for name, (lean, forward) in SIDES.items():
            rates[name].append(rate(args.task, args.steps, model, lean, forward))
    for name, r in rates.items():
        print(f"PPO, {name:<30} {', '.join(f'{x:.0f}' for x in r)} steps/s (median {np.median(r):.0f})")
    first, last = rates[next(iter(SIDES))], rates[list(SIDES)[-1]]
    ratios = [b / a for a, b in zip(first, last, strict=True)]
    print(f"round ratios: {', '.join(f'{r:.3f}' for r in ratios)}")
    print(f"ratio: {float(np.median(ratios)):.3f}")

if __name__ == "__main__":
    main()
