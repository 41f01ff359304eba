"""Which RL-time transformation of a learned Atari reward ranks what it should? Offline, per run: for each
transformation of the members' outputs, the Pearson/Spearman correlation of the per-episode learned return
with the game score on the held-out noise rollouts ("synthetic") and on the demonstrations ("initial"), and
the accuracy on the test pairs (held-out snippets ranked by noise), from the same member outputs.

    python results/atari_reward_transforms.py runs/kfm/KungFuMaster-lerp-0 ... > OUT.md

The transformations: D-REX's sigmoid of the raw output (the Atari presets' `sigmoid`), the raw output
(`none`), the output divided by its training std (`scale`), standardised on the training data (`fixed`),
and the sigmoid of the standardised output (`sigmoid-fixed`: listed to see whether the sigmoid's bound or
its offset does the work). Nothing is trained or rerun.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from lerp.analysis.metrics import correlation, snippet_sums
from lerp.data import trajectories as tj
from lerp.data.pairs import PairSet
from lerp.envs import task_spaces
from lerp.rewards.model import RewardModel
from lerp.rewards.normalizers import get_normalizer


def transforms(model: RewardModel) -> dict[str, Callable[[np.ndarray], np.ndarray]]:
    names = {"sigmoid": "sigmoid", "none": "none", "scale": "scale", "fixed": "fixed",
             "sigmoid of fixed": "sigmoid-fixed"}
    norms = {label: get_normalizer(name, model) for label, name in names.items()}
    return {label: (lambda m, n=n: n(m, False)) for label, n in norms.items()}


def main() -> None:
    print("| run | transformation | corr. synthetic (Pearson / Spearman) | corr. initial (Pearson / Spearman) "
          "| test-pair accuracy |")
    print("|---|---|---|---|---|")
    for folder in map(Path, sys.argv[1:]):
        cfg = json.loads((folder / "config.json").read_text())
        spaces = task_spaces(cfg["task"])
        model = RewardModel.load(folder / "reward")
        held = tj.load(folder / "rollouts" / "heldout.npz", *spaces)
        demos = tj.load(folder / "demos" / "demos.npz", *spaces)
        test = PairSet.from_arrays(tj.read_npz(folder / "pairs" / "pairs.npz"), "test_")
        members = {id(t): model.predict_members_traj(t) for t in [*held, *demos]}
        for name, f in transforms(model).items():
            step = {k: f(m).mean(0) for k, m in members.items()}
            cells = []
            for trajs in (held, demos):
                c = correlation([float(step[id(t)].sum()) for t in trajs], [t.ret for t in trajs])
                cells.append(f"{c['pearson']:.3f} / {c['spearman']:.3f}")
            better, worse = snippet_sums([step[id(t)] for t in held], test)
            print(f"| {folder.name} (seed {cfg['seed']}) | {name} | {cells[0]} | {cells[1]} "
                  f"| {np.mean(better > worse):.3f} |", flush=True)


if __name__ == "__main__":
    main()
