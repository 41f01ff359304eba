"""Atari PPO steps/s on the learned reward against the same PPO on the true score.

Both sides run :func:`lerp.algorithms.ppo.train_ppo` with the Atari preset's PPO (8 envs x 128 steps, the
Nature CNN policy, its precision) and seed; the learned side adds the CNN reward ensemble (3 members, the
D-REX reference's network, score rows masked, in the arithmetic the reward stage trains it in) and its
sigmoid. Prints the reward ensemble's cost per vectorised step (the fused network PPO uses, and the members
called one by one), agent steps/s and frames/s of each side and ``ratio: X`` (learned / true score) as its
last line. Goal: ratio >= 0.9.

    python benchmarks/atari_ppo.py [--game Pong] [--steps 4096]
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from lerp.algorithms.ppo import train_ppo
from lerp.config import resolve
from lerp.envs import get_task, task_spaces
from lerp.nets import resolve_precision
from lerp.rewards.model import RewardModel, fast_ensemble


def steps_per_second(task: str, steps: int, model: RewardModel | None, precision: str | None = None) -> float:
    cfg = resolve(task, "quick")
    ppo = cfg.ppo if precision is None else dataclasses.replace(cfg.ppo, precision=precision)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        train_ppo(task, ppo, steps, seed=0, out=Path(tmp), model=model, reward_norm=cfg.rl.reward_norm,
                  desc="bench")
        return steps / (time.perf_counter() - start)


def ms_per_call(fn: Callable[[np.ndarray], np.ndarray], x: np.ndarray, calls: int = 300) -> float:
    for _ in range(20):
        fn(x)
    start = time.perf_counter()
    for _ in range(calls):
        fn(x)
    return (time.perf_counter() - start) / calls * 1e3


def reward_costs(model: RewardModel, n_envs: int) -> tuple[float, float]:
    """Milliseconds per vectorised step of the reward ensemble: fused (what PPO runs), and one call per member."""
    x = np.random.default_rng(0).integers(0, 256, size=(n_envs, *model.obs_shape), dtype=np.uint8)
    bf16 = model.meta.get("precision") == "bfloat16"

    def one_by_one(x: np.ndarray) -> np.ndarray:
        with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            out: np.ndarray = model(model._inputs(x, None)).float().numpy()
        return out
    return ms_per_call(fast_ensemble(model), x), ms_per_call(one_by_one, x)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--game", default="Pong")
    parser.add_argument("--steps", type=int, default=4096)
    args = parser.parse_args()
    torch.set_num_threads(1)
    task = f"ALE/{args.game}-v5"
    obs_space, act_space = task_spaces(task)
    torch.manual_seed(0)
    model = RewardModel(tuple(obs_space.shape), int(act_space.n), ensemble=3,
                        frame_mask=get_task(task).frame_mask).eval()
    model.meta["precision"] = resolve_precision(resolve(task, "quick").reward.precision)  # as trained
    fused, separate = reward_costs(model, resolve(task, "quick").ppo.n_envs)
    print(f"reward ensemble per vectorised step: {fused:.2f} ms fused, {separate:.2f} ms one call per member")
    truth = steps_per_second(task, args.steps, None)
    learned = steps_per_second(task, args.steps, model)
    truth = (truth + steps_per_second(task, args.steps, None)) / 2  # bracket the learned run against drift
    fp32 = steps_per_second(task, args.steps, None, precision="float32")
    prec = resolve(task, "quick").ppo.precision
    print(f"PPO on the true score, float32 updates: {fp32:.0f} agent steps/s")
    print(f"PPO on the true score ({prec}): {truth:.0f} agent steps/s ({4 * truth:.0f} frames/s; "
          f"{truth / fp32:.2f}x float32)")
    print(f"PPO on the learned reward: {learned:.0f} agent steps/s ({4 * learned:.0f} frames/s)")
    print(f"ratio: {learned / truth:.3f}")


if __name__ == "__main__":
    main()
