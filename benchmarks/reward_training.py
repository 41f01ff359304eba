"""Reward-training throughput: minibatches of pairs against one pair per optimiser step.

Same data (HalfCheetah-sized random rollouts, 50-step snippets), same 2x256 network, same trainer
(`lerp.reward.train_reward`), one member; only ``batch_size`` differs. Prints pairs/s of each and
``ratio: X`` (batched / one-pair) as its last line. Goal: ratio >= 3.

    python benchmarks/reward_training.py [--threads 1]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from gymnasium import spaces

from lerp.config import RewardConfig
from lerp.data.pairs import make_pairs
from lerp.data.trajectories import Trajectory
from lerp.rewards.training import train_reward


def data(seed: int = 0) -> list[Trajectory]:
    rng = np.random.default_rng(seed)
    return [Trajectory(obs=rng.normal(size=(1001, 17)).astype(np.float32), acts=np.zeros((1000, 6), np.float32),
                       rews=np.zeros(1000), eta=eta) for eta in np.linspace(0, 0.95, 20) for _ in range(2)]


def pairs_per_second(trajs: list[Trajectory], batch_size: int, seconds: float) -> float:
    rng = np.random.default_rng(1)
    train = make_pairs(trajs, 5000, 50, rng, member=0)
    val = make_pairs(trajs, 10, 50, rng)
    # calibrate the number of updates to run for about `seconds`
    updates = 20
    while True:
        cfg = RewardConfig(ensemble=1, batch_size=batch_size, max_updates=updates, eval_every=10**9, patience=10**9)
        start = time.perf_counter()
        train_reward(trajs, train, val, cfg, spaces.Box(-np.inf, np.inf, (17,)), spaces.Box(-1, 1, (6,)), seed=0,
                     show_progress=False)
        dt = time.perf_counter() - start
        if dt > seconds or updates > 10**6:
            return updates * batch_size / dt
        updates = int(updates * max(2.0, 1.2 * seconds / max(dt, 1e-3)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    trajs = data()
    batched = pairs_per_second(trajs, 64, args.seconds)
    single = pairs_per_second(trajs, 1, args.seconds)
    print(f"batched (64 pairs/step): {batched:.0f} pairs/s")
    print(f"one pair per step:       {single:.0f} pairs/s")
    print(f"ratio: {batched / single:.2f}")


if __name__ == "__main__":
    main()
