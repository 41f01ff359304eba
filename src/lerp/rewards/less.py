"""LESS as a preference objective: the pair weight from the state-action similarity of the two snippets.

Sources. The LERP paper's baseline: "LESS is a modified version of LERP where the weighted factor is
computed by the similarity of state-action pairs", and "when the two trajectories are closer, the factor
becomes more noteworthy". LESS itself (Bobu et al., HRI 2020, "LESS is More: Rethinking Probabilistic
Models of Human Behavior") is a Boltzmann choice model whose probability of an option is divided by the
density of similar options in a feature space, P(xi) ~ exp(beta R(xi)) / sum_xi' s(phi(xi), phi(xi')).
For a choice between two options that correction is symmetric and cancels, so we implement the LERP
paper's reading, which keeps LERP's form and swaps its noise gap for a feature distance:

    phi(tau) = mean over the snippet's steps of the standardised (s_{t+1}, a_t)   (a_t one-hot if discrete)
    d        = || phi(tau_better) - phi(tau_worse) ||_2 / sqrt(dim phi)
    w        = 1 / sqrt(max(d / d_median, 0.05))

``d_median`` is the median distance over the training pairs, so a typical pair weighs 1 (as in D-REX),
a pair twice as close weighs sqrt(2), and the floor 0.05 bounds the weight by 4.47 (LERP's largest,
for a (0.90, 0.95) pair, is 4.3). Standardisation uses the mean and std of all rollout transitions.
The features are state-action whatever the reward model reads (``reward.use_actions``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from lerp.data.pairs import PairSet, first_steps
from lerp.data.trajectories import Trajectory
from lerp.envs.base import action_features
from lerp.rewards.objectives import Objective, PairContext

if TYPE_CHECKING:  # torch is imported where the weight is computed: the registry is read without it
    import torch

MIN_RELATIVE_DISTANCE = 0.05


def _weight(ctx: PairContext) -> torch.Tensor:
    import torch

    assert ctx.distance is not None
    return 1.0 / torch.sqrt(ctx.distance.clamp_min(MIN_RELATIVE_DISTANCE))


def snippet_features(trajs: Sequence[Trajectory], pairs: PairSet, act_space: Any) -> tuple[np.ndarray, np.ndarray]:
    """phi of the better and the worse snippet of every pair, each [N, D]."""
    xs = [np.concatenate([t.obs[1:].reshape(len(t), -1), action_features(act_space, t.acts)], axis=1)
          for t in trajs]
    flat = np.concatenate(xs)
    mean, std = flat.mean(0), flat.std(0) + 1e-6
    z = (flat - mean) / std
    idx, mask = pairs.flat_steps(first_steps([len(x) for x in xs]))
    phi = np.einsum("bsld,bsl->bsd", z[idx], mask) / mask.sum(-1)[..., None]  # [B, 2, D]
    return phi[:, 0], phi[:, 1]


def raw_distances(trajs: Sequence[Trajectory], pairs: PairSet, act_space: Any) -> np.ndarray:
    """d of every pair (before scaling by the training median)."""
    fb, fw = snippet_features(trajs, pairs, act_space)
    return np.linalg.norm(fb - fw, axis=1) / np.sqrt(fb.shape[1])


def pair_distances(trajs: Sequence[Trajectory], splits: dict[str, PairSet], act_space: Any) -> dict[str, np.ndarray]:
    """d / d_median per split, the median taken over the ``train`` split."""
    raw = {name: raw_distances(trajs, p, act_space) for name, p in splits.items()}
    scale = float(np.median(raw["train"])) if "train" in raw and len(raw["train"]) else 1.0
    return {name: d / max(scale, 1e-12) for name, d in raw.items()}


OBJECTIVE = Objective(
    "less", "LESS baseline: LERP with the pair weight from the two snippets' state-action similarity, "
    "1/sqrt(d/median d)", _weight, needs_eta_order=False, pair_distances=pair_distances)
