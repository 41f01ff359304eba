"""Reward-ensemble training against this machine's matmul roofline, in float32 and bfloat16.

Prints: the roofline (GFLOP/s of one large matmul of the reward net's hidden size, float32 and bfloat16);
the trainer's throughput (`lerp.rewards.training.train_reward`, quick preset's network: 2x256 MLP on
50-step snippets, minibatches of 64 pairs, one member) in pairs/s and in GFLOP/s of the network's
forward and backward passes, for ``reward.precision`` float32 and bfloat16, on 1 and 2 threads; and, last,
``ratio: X`` = bfloat16 pairs/s / float32 pairs/s on one thread (what a run of a sweep gets here).

    python benchmarks/reward_precision.py [--seconds 8]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from gymnasium import spaces

from lerp.config import RewardConfig
from lerp.data.pairs import make_pairs
from lerp.rewards.training import train_reward

try:  # run as a script from the repository root, or as a module
    from reward_training import data
except ImportError:  # pragma: no cover
    from benchmarks.reward_training import data

HIDDEN, OBS, SNIPPET, BATCH = 256, 17, 50, 64


def roofline(dtype: torch.dtype, seconds: float = 2.0) -> float:
    a = torch.randn(BATCH * 2 * SNIPPET, HIDDEN).to(dtype)
    b = torch.randn(HIDDEN, HIDDEN).to(dtype)
    a @ b
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        a @ b
        n += 1
    return n * 2 * a.shape[0] * HIDDEN * HIDDEN / (time.perf_counter() - start) / 1e9


def flops_per_pair() -> float:
    """Multiply-adds of the 2x256 net on one pair's 2 x 50 states, times 2 (FLOPs) times 3 (forward and
    the two matmuls of the backward pass)."""
    macs = OBS * HIDDEN + HIDDEN * HIDDEN + HIDDEN
    return 2 * SNIPPET * macs * 2 * 3


def pairs_per_second(precision: str, seconds: float) -> float:
    trajs = data()
    rng = np.random.default_rng(1)
    train = make_pairs(trajs, 5000, SNIPPET, rng, member=0)
    val = make_pairs(trajs, 10, SNIPPET, rng)
    updates = 20
    while True:
        cfg = RewardConfig(ensemble=1, batch_size=BATCH, max_updates=updates, eval_every=10**9, patience=10**9,
                           precision=precision)
        start = time.perf_counter()
        train_reward(trajs, train, val, cfg, spaces.Box(-np.inf, np.inf, (OBS,)), spaces.Box(-1, 1, (6,)), seed=0,
                     show_progress=False)
        dt = time.perf_counter() - start
        if dt > seconds:
            return updates * BATCH / dt
        updates = int(updates * max(2.0, 1.2 * seconds / max(dt, 1e-3)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=8.0)
    args = parser.parse_args()
    rates: dict[tuple[str, int], float] = {}
    for threads in (1, 2):
        torch.set_num_threads(threads)
        f32, bf16 = roofline(torch.float32), roofline(torch.bfloat16)
        print(f"{threads} thread(s): matmul roofline float32 {f32:.0f} GFLOP/s, bfloat16 {bf16:.0f} GFLOP/s")
        for precision in ("float32", "bfloat16"):
            rate = rates[precision, threads] = pairs_per_second(precision, args.seconds)
            print(f"  train_reward {precision:<8}: {rate:6.0f} pairs/s = {rate * flops_per_pair() / 1e9:5.0f} GFLOP/s "
                  f"({rate * flops_per_pair() / 1e9 / (f32 if precision == 'float32' else bf16):.0%} of its roofline)")
    print(f"ratio: {rates['bfloat16', 1] / rates['float32', 1]:.2f}")


if __name__ == "__main__":
    main()
