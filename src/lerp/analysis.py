"""Reward-inference metrics (Table 2 and Figure 2 of the paper).

* correlation of predicted and true returns, per trajectory (Pearson, with Spearman beside it);
* preference accuracy on held-out pairs, on all of them ("entire") and on the sixth with the
  smallest |log eta_i - log eta_j| ("similar").
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy import stats

from lerp.preferences import PairSet, similar_mask
from lerp.reward import RewardModel, SnippetIndex, pair_accuracy
from lerp.trajectories import Trajectory


def correlation(pred: Sequence[float], true: Sequence[float]) -> dict[str, float]:
    """Pearson and Spearman correlation; NaN when either side is constant or has < 3 points."""
    p, t = np.asarray(pred, float), np.asarray(true, float)
    ok = np.isfinite(p) & np.isfinite(t)
    p, t = p[ok], t[ok]
    if len(p) < 3 or np.ptp(p) == 0 or np.ptp(t) == 0:
        return {"pearson": float("nan"), "spearman": float("nan"), "n": int(len(p))}
    return {"pearson": float(stats.pearsonr(p, t)[0]), "spearman": float(stats.spearmanr(p, t)[0]),
            "n": int(len(p))}


def preference_accuracy(correct: np.ndarray, eta_better: np.ndarray, eta_worse: np.ndarray,
                        eta_floor: float) -> dict[str, float]:
    """Accuracy on all pairs and on the "similar" sixth (Figure 2)."""
    sim = similar_mask(eta_better, eta_worse, eta_floor=eta_floor)
    return {"entire": float(np.mean(correct)) if len(correct) else float("nan"),
            "similar": float(np.mean(correct[sim])) if sim.any() else float("nan"),
            "n_entire": int(len(correct)), "n_similar": int(sim.sum())}


def reward_metrics(model: RewardModel, heldout: Sequence[Trajectory], test_pairs: PairSet,
                   demos: Sequence[Trajectory], unseen: Sequence[Trajectory] = (),
                   eta_floor: float = 0.01) -> dict[str, Any]:
    """All reward-inference numbers of one model, with the per-trajectory values for scatter plots."""
    correct = pair_accuracy(model, SnippetIndex(heldout, model.use_actions), test_pairs)
    acc = preference_accuracy(correct, test_pairs.eta_better, test_pairs.eta_worse, eta_floor)
    out: dict[str, Any] = {"pref_acc_entire": acc["entire"], "pref_acc_similar": acc["similar"],
                           "n_test_pairs": acc["n_entire"], "n_similar_pairs": acc["n_similar"]}
    best = max((d.ret for d in demos), default=float("inf"))
    better = [t for t in unseen if t.ret > best]  # the paper's "better agent": above the demonstrations' best
    for name, trajs in (("synthetic", heldout), ("initial", demos), ("unseen", unseen), ("better", better)):
        pred = [model.predict_return(t) for t in trajs]
        true = [t.ret for t in trajs]
        c = correlation(pred, true)
        out[f"corr_{name}"] = c["pearson"]
        out[f"spearman_{name}"] = c["spearman"]
        out[f"points_{name}"] = {"predicted": pred, "true": true}
    return out
