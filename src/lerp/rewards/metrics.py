"""Reward-inference metrics (Table 2 and Figure 2 of the paper), computed by the reward stage and gathered by
:mod:`lerp.analysis`.

* correlation of predicted and true returns, per trajectory (Pearson, with Spearman beside it);
* preference accuracy on held-out pairs, on all of them ("entire") and on the sixth with the
  smallest |log eta_i - log eta_j| ("similar").

The headline numbers (``corr_*``, ``spearman_*``, ``pref_acc_*``) are those of the reward PPO optimises
(:class:`~lerp.rewards.normalizers.LearnedReward`: members normalised, averaged, minus the control
penalty) when it is given; the raw ensemble mean's numbers are beside them as ``raw_*``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from scipy import stats

from lerp.data.pairs import DEFAULT_ETA_FLOOR, PairSet, first_steps, similar_mask
from lerp.data.trajectories import Trajectory
from lerp.rewards.model import RewardModel
from lerp.rewards.normalizers import LearnedReward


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


def snippet_sums(step_rewards: Sequence[np.ndarray], pairs: PairSet) -> tuple[np.ndarray, np.ndarray]:
    """Summed per-step rewards of each pair's better and worse snippet."""
    flat = np.concatenate([np.asarray(r, dtype=np.float64) for r in step_rewards])
    idx, mask = pairs.flat_steps(first_steps([len(r) for r in step_rewards]))
    sums = (flat[idx] * mask).sum(-1)  # [B, 2]
    return sums[:, 0], sums[:, 1]


def _metrics(reward_of: Callable[[Trajectory], np.ndarray], heldout: Sequence[Trajectory], test_pairs: PairSet,
             sets: dict[str, Sequence[Trajectory]], eta_floor: float, prefix: str) -> dict[str, Any]:
    done: dict[int, np.ndarray] = {}  # the sets share trajectories (held-out = synthetic, better within unseen)

    def step_reward(t: Trajectory) -> np.ndarray:
        if id(t) not in done:
            done[id(t)] = reward_of(t)
        return done[id(t)]

    better, worse = snippet_sums([step_reward(t) for t in heldout], test_pairs)
    acc = preference_accuracy(better > worse, test_pairs.eta_better, test_pairs.eta_worse, eta_floor)
    out: dict[str, Any] = {f"{prefix}pref_acc_entire": acc["entire"], f"{prefix}pref_acc_similar": acc["similar"]}
    if not prefix:
        out.update(n_test_pairs=acc["n_entire"], n_similar_pairs=acc["n_similar"])
    for name, trajs in sets.items():
        pred = [float(step_reward(t).sum()) for t in trajs]
        true = [t.ret for t in trajs]
        c = correlation(pred, true)
        out[f"{prefix}corr_{name}"] = c["pearson"]
        out[f"{prefix}spearman_{name}"] = c["spearman"]
        out[f"{prefix}points_{name}"] = {"predicted": pred, "true": true}
    return out


def reward_metrics(model: RewardModel, heldout: Sequence[Trajectory], test_pairs: PairSet,
                   demos: Sequence[Trajectory], unseen: Sequence[Trajectory] = (),
                   eta_floor: float = DEFAULT_ETA_FLOOR, rl_reward: LearnedReward | None = None) -> dict[str, Any]:
    """All reward-inference numbers of one model, with the per-trajectory values for scatter plots.

    With ``rl_reward`` the headline numbers are those of the reward PPO optimises and the raw ensemble
    mean's are beside them as ``raw_*``; without it the headline numbers are the raw ensemble mean's."""
    best = max((d.ret for d in demos), default=float("inf"))
    better = [t for t in unseen if t.ret > best]  # the paper's "better agent": above the demonstrations' best
    sets = {"synthetic": heldout, "initial": demos, "unseen": unseen, "better": better}

    def raw(t: Trajectory) -> np.ndarray:
        return model.predict_members_traj(t).mean(0)

    if rl_reward is None:
        return {**_metrics(raw, heldout, test_pairs, sets, eta_floor, ""), "reward_for_metrics": "raw"}

    def rl(t: Trajectory) -> np.ndarray:
        return rl_reward(t.obs[1:], t.acts, learning=False)

    out = _metrics(rl, heldout, test_pairs, sets, eta_floor, "")
    raw_out = _metrics(raw, heldout, test_pairs, sets, eta_floor, "raw_")
    return {**out, **{k: v for k, v in raw_out.items() if not k.startswith("raw_points_")},
            "reward_for_metrics": "rl"}
