"""Which inputs make a HalfCheetah reward rank faster gaits in reverse? For each run's reward (the raw ensemble
mean, no control penalty, no retraining), the Pearson correlation of predicted and true return on the better
agents (true return above the run's best demonstration) when one group of the reward's inputs is held at the
demonstrations' mean, so that the reward reads the other groups only:

- posture: root height, pitch and the six joint angles (obs 0-7);
- body velocity: forward and vertical velocity and pitch rate (obs 8-10);
- joint velocities: the six joint angular velocities (obs 11-16).

    python results/hc_feature_ablation.py --unseen runs/paper/HalfCheetah-v5-lerp-1/unseen/unseen.npz \
        runs/hcepl/HalfCheetah-v5-lerp-?
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from lerp.analysis.metrics import correlation
from lerp.data import trajectories as tj
from lerp.envs import task_spaces
from lerp.rewards.model import RewardModel

TASK = "HalfCheetah-v5"
GROUPS = {"posture": slice(0, 8), "body velocity": slice(8, 11), "joint velocities": slice(11, 17)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--unseen", required=True, type=Path)
    ap.add_argument("runs", nargs="+", type=Path)
    args = ap.parse_args()
    spaces = task_spaces(TASK)
    unseen = tj.load(args.unseen, *spaces)
    # each variant: its name and the groups held at the demonstrations' mean
    variants = [("all inputs", ()), *((f"{g} held", (g,)) for g in GROUPS),
                *((f"{g} only", tuple(o for o in GROUPS if o != g)) for g in GROUPS)]
    print("| run | better agents | " + " | ".join(name for name, _ in variants) + " |")
    print("|---|---|" + "---|" * len(variants))
    rows = []
    for folder in args.runs:
        model = RewardModel.load(folder / "reward")
        demos = tj.load(folder / "demos" / "demos.npz", *spaces)
        mean = np.concatenate([d.obs for d in demos]).mean(0)
        better = [t for t in unseen if t.ret > max(d.ret for d in demos)]
        true = [t.ret for t in better]
        states = np.concatenate([t.obs[1:] for t in better])  # every better agent's s_{t+1}, predicted at once
        starts = np.cumsum([0] + [len(t) for t in better[:-1]])
        cells = []
        for _, held in variants:
            obs = states.copy()
            for g in held:
                obs[:, GROUPS[g]] = mean[GROUPS[g]]
            pred = np.add.reduceat(model.predict(obs).astype(np.float64), starts)
            cells.append(correlation(list(pred), true)["pearson"])
        rows.append(cells)
        print(f"| {folder.parent.name}/{folder.name} | {len(better)} | " + " | ".join(f"{c:.2f}" for c in cells)
              + " |", flush=True)
    a = np.asarray(rows)
    print("| mean +- std | | " + " | ".join(f"{m:.2f} +- {s:.2f}" for m, s in zip(a.mean(0), a.std(0), strict=True))
          + " |")


if __name__ == "__main__":
    main()
