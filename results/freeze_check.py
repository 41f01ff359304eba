"""How steady is a frozen demonstrator? Per run: the freeze test's reading (``demonstrator.json``), the
demonstrations' returns, and the frozen checkpoint played again on N fresh starts in the demonstrations'
policy mode, with the share of episodes above the target (nothing is retrained; the run folders are read).

    python results/freeze_check.py runs/hc9/HalfCheetah-v5-lerp-{0..8} --episodes 20 > OUT.md
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from lerp.data import trajectories as tj
from lerp.data.rollouts import collect
from lerp.envs import task_spaces
from lerp.policies import PPOPolicy


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=20_000, help="first start's seed (not a seed the runs used)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    print(f"| run | frozen at (steps) | freeze test (episodes) | target | demonstrations mean (returns) | "
          f"replayed mean +- std over {args.episodes} | share above target |")
    print("|---|---|---|---|---|---|---|")
    for folder in map(Path, args.runs):
        cfg = json.loads((folder / "config.json").read_text())
        frozen = json.loads((folder / "demonstrator" / "demonstrator.json").read_text())
        demos = tj.load(folder / "demos" / "demos.npz", *task_spaces(cfg["task"]))
        policy = PPOPolicy.load(folder / "demonstrator" / frozen["demonstrator"],
                                deterministic=cfg["demos"]["deterministic"])
        trajs = collect(cfg["task"], policy, args.episodes, seed=args.seed, max_steps=cfg["demos"]["max_steps"])
        rets = np.array([t.ret for t in trajs])
        target = frozen["target_return"]
        share = f"{np.mean(rets >= target):.2f}" if target is not None else "-"
        d = [t.ret for t in demos]
        print(f"| {folder.name} | {frozen['timesteps']} | {frozen['eval_return']:.0f} "
              f"({cfg['demonstrator'].get('checkpoint_episodes', 3)}) | {target} | {np.mean(d):.0f} "
              f"({', '.join(f'{x:.0f}' for x in d)}) | {rets.mean():.0f} +- {rets.std():.0f} | {share} |", flush=True)


if __name__ == "__main__":
    main()
