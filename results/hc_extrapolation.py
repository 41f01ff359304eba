"""Why does a HalfCheetah reward rank the better agents badly? Offline, per run: the Pearson correlation of
the per-episode learned return with the true return on the better agents' trajectories (those above the
run's best demonstration, as `lerp analyze` selects them), for the reward PPO optimised and with its parts
taken away one at a time: the control penalty c |a|^2, the clamp of each input to its training range
(`reward.clip_inputs`), both. Nothing is retrained; the models are read from the run folders.

    python results/hc_extrapolation.py --unseen runs/unseen/HalfCheetah-v5/unseen/unseen.npz \
        runs/hc9/HalfCheetah-v5-lerp-? > OUT.md
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from lerp.analysis.metrics import correlation
from lerp.config import from_dict
from lerp.data import trajectories as tj
from lerp.envs import task_spaces
from lerp.pipeline.stages import ctrl_cost
from lerp.rewards.model import RewardModel
from lerp.rewards.normalizers import LearnedReward

VARIANTS = ("as PPO saw it", "no control penalty", "no input clamp", "neither")


def returns(model: RewardModel, cfg, trajs, variant: str) -> list[float]:  # type: ignore[no-untyped-def]
    if variant in ("no input clamp", "neither"):
        model.in_lo.fill_(-torch.inf)
        model.in_hi.fill_(torch.inf)
    c = 0.0 if variant in ("no control penalty", "neither") else ctrl_cost(cfg)
    reward = LearnedReward(model, cfg.rl.reward_norm, c, task_spaces(cfg.task)[1], cfg.rl.ensemble_penalty)
    return [reward.trajectory_return(t) for t in trajs]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--unseen", required=True, help="trajectories of better agents (.npz with true rewards)")
    args = ap.parse_args()
    print("| run | better trajectories | " + " | ".join(VARIANTS) + " |")
    print("|---|---|" + "---|" * len(VARIANTS))
    table: dict[str, list[float]] = {v: [] for v in VARIANTS}
    for folder in map(Path, args.runs):
        cfg = from_dict(json.loads((folder / "config.json").read_text()))
        unseen = tj.load(args.unseen, *task_spaces(cfg.task))
        best = max(t.ret for t in tj.load(folder / "demos" / "demos.npz", *task_spaces(cfg.task)))
        better = [t for t in unseen if t.ret > best]
        cells = []
        for v in VARIANTS:
            model = RewardModel.load(folder / "reward")
            r = correlation(returns(model, cfg, better, v), [t.ret for t in better])["pearson"]
            table[v].append(r)
            cells.append(f"{r:.2f}")
        print(f"| {folder.name} | {len(better)} | " + " | ".join(cells) + " |", flush=True)
    print("| mean +- std | | " + " | ".join(f"{np.mean(table[v]):.2f} +- {np.std(table[v]):.2f}" for v in VARIANTS)
          + " |")


if __name__ == "__main__":
    main()
