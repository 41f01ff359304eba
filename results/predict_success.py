"""Can a user tell, without the true reward, whether a run beat its demonstrator? Per run, signals that need no
ground truth, beside the outcome (true return above the demonstrations' mean, forward progress at least
theirs), and for each signal how well it separates the runs that beat from those that do not (AUC: the chance
that a random beating run scores higher than a random failing one; 0.5 is no information).

Signals (none reads a true reward):
- ``learned gap``: the learned return (normalised, minus the control penalty, as PPO saw it) of the learner's
  last 20 training episodes minus the demonstrations' (``results/learned_vs_demos.py``; the rewards are
  divided by their training spread, so the gap is in comparable units across runs);
- ``val acc``: the members' best validation accuracy on noise-labelled pairs (mean over members);
- ``test acc``: accuracy on the held-out rollouts' noise-labelled test pairs (``pref_acc_entire``);
- ``eta rank``: Spearman correlation of the learned return of the held-out rollouts with -eta (does the reward
  order the noise levels it was trained on, on episodes it never saw).

    python results/predict_success.py runs/hc9/HalfCheetah-v5-lerp-? runs/hcepl/HalfCheetah-v5-lerp-? ...
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
from learned_vs_demos import demos_learned
from scipy import stats

from lerp.analysis.table import beats_with_progress
from lerp.data import trajectories as tj
from lerp.envs import task_spaces


def signals(folder: Path) -> dict[str, float]:
    cfg, reward, _, d_learned = demos_learned(folder)
    report = json.loads((folder / "report.json").read_text())
    held = tj.load(folder / "rollouts" / "heldout.npz", *task_spaces(cfg["task"]))
    episodes = json.loads((folder / "rl" / "train_episodes.json").read_text())
    l_learned = float(np.mean(episodes["learned_return_last20"]))
    training = json.loads((folder / "reward" / "training.json").read_text())
    held_ret = [float(reward.model.predict(t.obs).sum()) for t in held]
    rho = stats.spearmanr(held_ret, [-t.eta for t in held]).statistic
    return {"learned gap": l_learned - d_learned,
            "val acc": float(np.mean([m["best_val_acc"] for m in training["members"]])),
            "test acc": float(report["reward"]["pref_acc_entire"]), "eta rank": float(rho),
            "beats": float(beats_with_progress(report)), "true": float(report["rl"]["mean"]),
            "demos": float(report["demos"]["mean"])}


def auc(pos: list[float], neg: list[float]) -> float:
    pos_a, neg_a = np.asarray(pos), np.asarray(neg)
    pos_a, neg_a = pos_a[np.isfinite(pos_a)], neg_a[np.isfinite(neg_a)]
    if not len(pos_a) or not len(neg_a):
        return float("nan")
    return float(stats.mannwhitneyu(pos_a, neg_a).statistic / (len(pos_a) * len(neg_a)))


def main() -> None:
    rows = []
    print("| run | demos | learner | beats+ | learned gap | val acc | test acc | eta rank |")
    print("|---|---|---|---|---|---|---|---|")
    for folder in map(Path, sys.argv[1:]):
        if not (folder / "report.json").exists() or not (folder / "reward" / "model.json").exists():
            continue
        s = signals(folder)
        rows.append(s)
        print(f"| {folder} | {s['demos']:.0f} | {s['true']:.0f} | {'yes' if s['beats'] else 'no'} | "
              f"{s['learned gap']:.0f} | {s['val acc']:.3f} | {s['test acc']:.3f} | {s['eta rank']:.2f} |")
    pos = [r for r in rows if r["beats"]]
    neg = [r for r in rows if not r["beats"]]
    print(f"\n{len(rows)} runs, {len(pos)} beat their demonstrations.\n")
    print("| signal | mean where beats | mean where not | AUC |")
    print("|---|---|---|---|")
    for key in ("learned gap", "val acc", "test acc", "eta rank"):
        p, n = [r[key] for r in pos], [r[key] for r in neg]
        print(f"| {key} | {np.nanmean(p):.3f} | {np.nanmean(n):.3f} | {auc(p, n):.2f} |")


if __name__ == "__main__":
    main()
