"""PPO's update (SB3's ``PPO.train``) on Atari frames, one thread: float32 against ``ppo.precision=bfloat16``
(:class:`lerp.algorithms.ppo.AutocastPPO`: the Nature CNN under bfloat16 autocast, heads, distribution and losses in
float32) and against autocast around the whole update (heads and distribution in bfloat16 too, which killed Pong's
CNN: results/atari-budget). Each side is built by ``make_ppo`` with the Atari preset's PPO and one rollout of the
game's true score (the same seed), then runs ``train()`` ``--rounds`` times in turn with the same minibatch
shuffles. Prints each side's seconds per update and, last, ``ratio: X``: the median over rounds of float32's time /
the CNN scope's.

    python benchmarks/ppo_precision.py [--task ALE/Pong-v5] [--rounds 5]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from typing import Any

import numpy as np
import torch
from threadpoolctl import threadpool_limits

import lerp.algorithms.ppo as ppo_module
from lerp.config import resolve


class WholeUpdateAutocast(ppo_module.AutocastPPO):
    """Autocast around all of ``train`` (the scope compared against, not one lerp runs)."""

    def train(self) -> None:
        with torch.autocast(self.device.type, dtype=torch.bfloat16):
            ppo_module.PPO.train(self)


def build(task: str, precision: str, whole: bool = False) -> Any:
    cfg = dataclasses.replace(resolve(task, "quick").ppo, precision=precision)
    venv = ppo_module.make_venv(task, cfg, seed=0)
    ppo = ppo_module.make_ppo(cfg, venv, seed=0, tensorboard=None)
    if whole:
        ppo.__class__ = WholeUpdateAutocast
    ppo.learn(cfg.n_envs * cfg.n_steps)  # one rollout in the buffer (and one update)
    return ppo


def timed_update(ppo: Any, seed: int) -> float:
    np.random.seed(seed)  # SB3's rollout buffer shuffles with numpy's global stream
    start = time.perf_counter()
    ppo.train()
    return time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--task", default="ALE/Pong-v5")
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    torch.set_num_threads(1)
    with threadpool_limits(limits=1):
        sides = {"float32": build(args.task, "float32"),
                 "bfloat16, the CNN (AutocastPPO)": build(args.task, "bfloat16"),
                 "bfloat16, the whole update": build(args.task, "bfloat16", whole=True)}
        times: dict[str, list[float]] = {name: [] for name in sides}
        for r in range(args.rounds + 1):
            for name, ppo in sides.items():
                t = timed_update(ppo, seed=r)
                if r:  # round 0 warms every side up
                    times[name].append(t)
    for name, ts in times.items():
        print(f"{name:<32} {', '.join(f'{t:.2f}' for t in ts)} s per update (median {np.median(ts):.2f} s)")
    f32, cnn, whole = times.values()
    slower = float(np.median([w / c for w, c in zip(whole, cnn, strict=True)]))
    print(f"whole update against the CNN scope: {slower:.3f}")
    ratios = [a / b for a, b in zip(f32, cnn, strict=True)]
    print(f"round ratios: {', '.join(f'{r:.3f}' for r in ratios)}")
    print(f"ratio: {float(np.median(ratios)):.3f}")


if __name__ == "__main__":
    main()
