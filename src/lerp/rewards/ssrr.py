"""SSRR (Chen, Paleja and Gombolay 2020): a reward regressed on a sigmoid noise-performance curve.

Given rollouts of an initial policy at noise levels eta (each scored by an initial reward, AIRL's g),

1. the per-level mean scores, rescaled to [0, 1], are fitted by least squares with
       sigma(eta) = c / (1 + exp(-k (eta - x0))) + y0          (:func:`fit_sigmoid`);
2. single snippets are drawn (a level, then one of its rollouts, a length uniform in
   [min_len, max_len), a start), each with the target  sigma(eta) / T * L * scale  (T the rollout's
   length, L the snippet's: the curve's return spread evenly over the steps);
3. each ensemble member regresses the sum of its per-step rewards over a snippet on the target:
   mean squared error plus ``l2`` times the sum of the squared weights (:func:`train_regression`).

As in the reference (``CORE-Robotics-Lab/SSRR``: ``script_experiment/noisy_dataset.py`` for the fit,
``Datasets/NoiseDataset.py`` and ``Agents/SSRRAgent.py`` for the regression): initial guess
(median eta, median score, 1, -1), 5000 snippets per member of 50 to 500 steps, scale 10, l2 0.1, Adam
1e-4 on 64 snippets. The reward network is LERP's (:class:`~lerp.rewards.model.RewardModel`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from scipy.optimize import least_squares
from scipy.special import expit

from lerp.data.trajectories import Trajectory
from lerp.errors import LerpError
from lerp.progress import progress
from lerp.rewards.model import RewardModel
from lerp.rewards.training import SnippetIndex


def sigmoid_curve(params: Sequence[float], eta: np.ndarray) -> np.ndarray:
    """sigma(eta) = c / (1 + exp(-k (eta - x0))) + y0 with params (x0, y0, c, k)."""
    x0, y0, c, k = params
    return c * expit(k * (np.asarray(eta, float) - x0)) + y0  # expit: no overflow for a steep fit


def fit_sigmoid(eta: np.ndarray, score: np.ndarray) -> np.ndarray:
    """Least-squares (x0, y0, c, k) of :func:`sigmoid_curve` through the points, from SSRR's initial guess."""
    eta, score = np.asarray(eta, float), np.asarray(score, float)
    if len(eta) < 4 or not np.all(np.isfinite(score)):
        raise LerpError(f"ssrr: fitting a sigmoid needs at least 4 finite points, got {len(eta)}")
    guess = np.array([np.median(eta), np.median(score), 1.0, -1.0])
    fit = least_squares(lambda p: sigmoid_curve(p, eta) - score, guess, method="lm", max_nfev=20000)
    return np.asarray(fit.x)


def level_scores(trajs: Sequence[Trajectory], scores: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The noise levels and the per-level mean score, min-max rescaled to [0, 1]."""
    etas = np.array([t.eta for t in trajs])
    levels = np.unique(etas)
    means = np.array([scores[etas == e].mean() for e in levels])
    span = means.max() - means.min()
    return levels, (means - means.min()) / span if span > 0 else np.zeros_like(means)


def sample_snippets(trajs: Sequence[Trajectory], n: int, min_len: int, max_len: int, rng: np.random.Generator
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` snippets: (rollout index, start, length), a level drawn uniformly, then one of its rollouts,
    a length uniform in [min_len, max_len) (at most the rollout's), then a start."""
    etas = np.array([t.eta for t in trajs])
    levels = np.unique(etas)
    by_level = [np.flatnonzero(etas == e) for e in levels]
    which = np.empty(n, np.int64)
    start = np.empty(n, np.int64)
    length = np.empty(n, np.int64)
    for i in range(n):
        members = by_level[rng.integers(len(levels))]
        j = int(members[rng.integers(len(members))])
        T = len(trajs[j])
        L = min(int(rng.integers(min_len, max_len)), T)
        which[i], length[i], start[i] = j, L, rng.integers(T - L + 1)
    return which, start, length


def train_regression(model: RewardModel, trajs: Sequence[Trajectory], curve: Sequence[float], *, snippets: int,
                     min_len: int, max_len: int, scale: float, l2: float, learning_rate: float, batch_size: int,
                     updates: int, seed: int, show_progress: bool = True) -> list[dict[str, Any]]:
    """Step 3 for every member of ``model`` (each on its own snippets); returns the loss history. The settings
    are SSRR's (``ssrr.snippets``, ``min_len``, ``max_len``, ``scale``, ``l2``, and ``reg_learning_rate``,
    ``reg_batch_size``, ``reg_updates`` as ``learning_rate``, ``batch_size``, ``updates``)."""
    rng = np.random.default_rng(seed)
    torch.manual_seed(seed)
    index = SnippetIndex(trajs, model.use_actions)
    target_per_step = np.array([sigmoid_curve(curve, np.array([t.eta]))[0] / len(t) * scale for t in trajs])
    history: list[dict[str, Any]] = []
    with progress(model.ensemble * updates, "ssrr reward", "update", disable=not show_progress) as bar:
        for m in range(model.ensemble):
            which, start, length = sample_snippets(trajs, snippets, min_len, max_len, rng)
            target = torch.as_tensor(target_per_step[which] * length, dtype=torch.float32)
            weights = [p for name, p in model.members[m].named_parameters() if name.endswith("weight")]
            opt = torch.optim.Adam(model.members[m].parameters(), lr=learning_rate)
            for u in range(1, updates + 1):
                rows = rng.integers(snippets, size=batch_size)
                steps = np.arange(length[rows].max())
                mask = steps[None, :] < length[rows][:, None]
                idx = index.offsets[which[rows]][:, None] + start[rows][:, None] + np.where(mask, steps[None, :], 0)
                pred = (model.member_forward(index.rows(idx), m) * torch.as_tensor(mask)).sum(-1)
                mse = ((pred - target[rows]) ** 2).mean()
                loss = mse + l2 * sum((w ** 2).sum() for w in weights)
                opt.zero_grad()
                loss.backward()
                opt.step()
                bar.update(1)
                if u % 100 == 0 or u == updates:
                    history.append({"member": m, "update": u, "mse": float(mse.detach())})
    return history
