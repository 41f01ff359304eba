"""PPO's update (SB3's ``PPO.train``) with lerp's policy and optimiser settings against SB3's own.

lerp's side is what ``lerp.algorithms.ppo.make_ppo`` builds: :class:`lerp.nets.actor_critic.MlpActorCritic`
(``evaluate_actions`` without the module calls and the ``Normal``) and Adam's ``foreach`` loop. SB3's side is
SB3's ``MlpPolicy`` with SB3's optimiser settings (on CPU, torch's per-parameter Adam loop). Both collect one
rollout of the task's true reward with the same seed, then run ``train()`` on that rollout ``--rounds`` times
each, in turn, with the same minibatch shuffles; the weights must come out identical (checked, the script
fails otherwise). Prints each side's seconds per update and, last, ``ratio: X``: the median over rounds of
SB3's time / lerp's.

    python benchmarks/ppo_update.py [--task HalfCheetah-v5] [--batch-size 64] [--rounds 5]

The paper preset's minibatch is 64 (320 gradient steps per 2048 environment steps), the quick preset's 256.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np
import torch
from threadpoolctl import threadpool_limits

import lerp.algorithms.ppo as ppo_module
from lerp.config import PPOConfig
from lerp.nets import sb3_policy_for

SB3_ADAM = {"eps": 1e-5}  # what SB3's ActorCriticPolicy gives Adam when it is given nothing


def build(task: str, cfg: PPOConfig, lean: bool) -> Any:
    ppo_module.sb3_policy_for = sb3_policy_for if lean else (lambda space: "MlpPolicy")
    adam = ppo_module.ADAM
    ppo_module.ADAM = adam if lean else SB3_ADAM
    try:
        venv = ppo_module.make_venv(task, cfg, seed=0)
        ppo = ppo_module.make_ppo(cfg, venv, seed=0, tensorboard=None)
    finally:
        ppo_module.sb3_policy_for, ppo_module.ADAM = sb3_policy_for, adam
    with ppo_module.no_distribution_checks():
        ppo.learn(cfg.n_envs * cfg.n_steps)  # one rollout in the buffer (and one update)
    return ppo


def timed_update(ppo: Any, seed: int) -> float:
    np.random.seed(seed)  # SB3's rollout buffer shuffles with numpy's global stream
    start = time.perf_counter()
    with ppo_module.no_distribution_checks():
        ppo.train()
    return time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--task", default="HalfCheetah-v5")
    ap.add_argument("--batch-size", type=int, default=64)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg = PPOConfig(batch_size=args.batch_size)
    with threadpool_limits(limits=1):
        sides = {"SB3 (MlpPolicy, per-parameter Adam)": build(args.task, cfg, lean=False),
                 "lerp (MlpActorCritic, foreach Adam)": build(args.task, cfg, lean=True)}
        times: dict[str, list[float]] = {name: [] for name in sides}
        for r in range(args.rounds + 1):
            for name, ppo in sides.items():
                t = timed_update(ppo, seed=r)
                if r:  # round 0 warms both up
                    times[name].append(t)
    sb3, ours = sides.values()
    for (key, p), q in zip(sb3.policy.state_dict().items(), ours.policy.state_dict().values(), strict=True):
        if not torch.equal(p, q):
            raise SystemExit(f"the two sides trained different weights ({key})")
    steps = cfg.n_epochs * (cfg.n_envs * cfg.n_steps // cfg.batch_size)
    for name, ts in times.items():
        print(f"{name:<38} {', '.join(f'{t:.2f}' for t in ts)} s per update "
              f"(median {np.median(ts):.2f} s, {1e3 * np.median(ts) / steps:.2f} ms per gradient step)")
    print(f"the same weights after {args.rounds + 2} updates of {steps} gradient steps: yes")
    ratios = [a / b for a, b in zip(*times.values(), strict=True)]
    print(f"round ratios: {', '.join(f'{r:.3f}' for r in ratios)}")
    print(f"ratio: {float(np.median(ratios)):.3f}")


if __name__ == "__main__":
    main()
