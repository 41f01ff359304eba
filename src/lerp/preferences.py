"""Preference learning, decomposed: pair weights and loss -> fragmenter (ranked snippet pairs).

The objectives (the paper's eqs. 11 and 14 and the LERP-L variant) differ only in the weight ``w``
that multiplies the difference of predicted snippet returns inside the Bradley-Terry likelihood::

    loss(pair) = -log sigmoid(w * (R_better - R_worse))

==========  ======================================================  ================================
objective   weight w                                                source
==========  ======================================================  ================================
drex        1                                                       eq. (11), D-REX
lerp        1 / sqrt(log eta_worse - log eta_better)                eq. (14), Corollary 1
lerp-l      |eta_worse - eta_better|                                LERP-L ("linear modified")
==========  ======================================================  ================================

The "better" snippet is the one produced with *less* noise. Eq. (14) as printed assumes
eta_i > eta_j and yet puts tau_i (the noisier one) first; the reading consistent with eq. (11),
with the ranking assumption J(tau_i) <= J(tau_j) for eta_i >= eta_j, and with the LERP-L paragraph
(which writes |log eta_i - log eta_j|) prefers the less noisy snippet, and that is what we do.

eta = 0 is one of the paper's levels and log 0 = -inf, which would give the pair weight 0 (LERP)
whatever the other level. Every eta is therefore raised to ``eta_floor`` (default 0.01) before the
logarithm; the floor is part of the reward config and recorded with every run.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from lerp.errors import LerpError
from lerp.trajectories import Trajectory

OBJECTIVES = ("drex", "lerp", "lerp-l")
DEFAULT_ETA_FLOOR = 0.01


def pair_weight(eta_better: torch.Tensor, eta_worse: torch.Tensor, objective: str,
                eta_floor: float = DEFAULT_ETA_FLOOR) -> torch.Tensor:
    """The objective's weight w for each pair (see the module docstring)."""
    if objective not in OBJECTIVES:
        raise LerpError(f"unknown objective {objective!r}; choose one of {', '.join(OBJECTIVES)}")
    for name, eta in (("eta_better", eta_better), ("eta_worse", eta_worse)):
        if torch.isnan(eta).any() or (eta < 0).any() or (eta > 1).any():
            raise LerpError(f"{name} must lie in [0, 1]")
    if objective == "drex":
        return torch.ones_like(eta_better)
    if not (eta_worse > eta_better).all():
        raise LerpError("every pair needs eta_worse > eta_better (the better snippet is the less noisy one)")
    if objective == "lerp-l":
        return eta_worse - eta_better
    if not 0.0 < eta_floor < 1.0:
        raise LerpError(f"eta_floor must lie in (0, 1), got {eta_floor}")
    gap = torch.log(eta_worse.clamp_min(eta_floor)) - torch.log(eta_better.clamp_min(eta_floor))
    if not (gap > 0).all():
        raise LerpError(f"a pair has both noise levels at or below eta_floor={eta_floor}; their LERP "
                        "weight is undefined (lower the floor or drop such pairs)")
    return 1.0 / torch.sqrt(gap)


def preference_loss(return_better: torch.Tensor | np.ndarray, return_worse: torch.Tensor | np.ndarray,
                    eta_better: torch.Tensor | np.ndarray, eta_worse: torch.Tensor | np.ndarray,
                    objective: str = "lerp", eta_floor: float = DEFAULT_ETA_FLOOR) -> torch.Tensor | np.ndarray:
    """Per-pair loss -log sigmoid(w * (R_better - R_worse)) of eq. (11) (drex), eq. (14) (lerp), LERP-L.

    ``return_better``/``return_worse`` are the predicted (summed) rewards of the less and the more
    noisy snippet, ``eta_*`` their noise levels. Returns a tensor (or an array, for array inputs)
    of the same shape, differentiable in the returns. With w = 1 this is the softmax cross-entropy
    of eq. (11); with w = 1/sqrt(log eta_worse - log eta_better) it is the negative summand of
    eq. (14) read with the less noisy snippet preferred; eta values are floored at ``eta_floor``
    before the log.
    """
    as_numpy = isinstance(return_better, np.ndarray)
    rb, rw, eb, ew = (torch.as_tensor(v, dtype=torch.float64 if as_numpy else None)
                      for v in (return_better, return_worse, eta_better, eta_worse))
    if rb.shape != rw.shape:
        raise LerpError(f"return_better has shape {tuple(rb.shape)} but return_worse {tuple(rw.shape)}")
    w = pair_weight(eb.to(rb.dtype), ew.to(rb.dtype), objective, eta_floor)
    loss = F.softplus(-w * (rb - rw))  # = -log sigmoid(w * (rb - rw)), numerically stable
    return loss.numpy() if as_numpy else loss


@dataclass(frozen=True)
class PairSet:
    """Ranked snippet pairs over a list of trajectories, one row per pair.

    ``better``/``worse`` index the trajectories, ``start_*`` the first action of each snippet,
    ``length_*`` its length (equal on both sides, except where a snippet runs into the end of an
    episode the task terminated, see ``absorbing`` in :func:`make_pairs`), ``eta_*`` the noise labels and
    ``member`` the ensemble member a training pair belongs to (-1 for validation/test pairs).
    """

    better: np.ndarray
    worse: np.ndarray
    start_better: np.ndarray
    start_worse: np.ndarray
    length_better: np.ndarray
    length_worse: np.ndarray
    eta_better: np.ndarray
    eta_worse: np.ndarray
    member: np.ndarray

    def __len__(self) -> int:
        return len(self.better)

    @classmethod
    def concat(cls, parts: Sequence[PairSet]) -> PairSet:
        return cls(**{k: np.concatenate([getattr(p, k) for p in parts]) for k in cls.__dataclass_fields__})

    def select(self, mask: np.ndarray) -> PairSet:
        return PairSet(**{k: getattr(self, k)[mask] for k in self.__dataclass_fields__})

    def arrays(self, prefix: str) -> dict[str, np.ndarray]:
        return {f"{prefix}{k}": getattr(self, k) for k in self.__dataclass_fields__}

    @classmethod
    def from_arrays(cls, data: dict[str, np.ndarray], prefix: str) -> PairSet:
        data = dict(data)
        if f"{prefix}length" in data:  # files written before per-side lengths
            data.setdefault(f"{prefix}length_better", data[f"{prefix}length"])
            data.setdefault(f"{prefix}length_worse", data[f"{prefix}length"])
        missing = [k for k in cls.__dataclass_fields__ if f"{prefix}{k}" not in data]
        if missing:
            raise LerpError(f"pair file lacks {', '.join(prefix + k for k in missing)}")
        return cls(**{k: data[f"{prefix}{k}"] for k in cls.__dataclass_fields__})


def make_pairs(trajs: Sequence[Trajectory], n_pairs: int, snippet_len: int, rng: np.random.Generator,
               min_eta_gap: float = 0.05, progress_prior: bool = True, member: int = -1,
               absorbing: bool = False) -> PairSet:
    """The fragmenter: ``n_pairs`` random pairs of snippets from trajectories of different noise levels.

    Each pair takes two trajectories whose noise levels differ by at least ``min_eta_gap``; the less
    noisy one is preferred. Snippets have the same length, ``min(snippet_len, T_better, T_worse)``.
    With ``progress_prior`` the better snippet starts no earlier than the worse one (where its
    episode is long enough), as in D-REX: later states of a better policy should be worth more.

    With ``absorbing``, a snippet of an episode that the task *terminated* (a fall, not the time limit)
    may run past its end: it is cut there, as if the agent then sat in an absorbing state of reward 0.
    Equal-length snippets leave the reward's offset unidentified (adding a constant to r changes no
    preference), and that offset decides whether staying alive is worth anything; snippets that run into
    a fall pin it down.
    """
    etas = np.array([t.eta for t in trajs])
    lengths = np.array([len(t) for t in trajs])
    term = np.array([t.terminated for t in trajs]) if absorbing else np.zeros(len(trajs), dtype=bool)
    if np.isnan(etas).any():
        raise LerpError("every rollout needs a noise label to build ranked pairs")
    levels = np.unique(etas)
    if len(levels) < 2:
        raise LerpError("ranked pairs need rollouts from at least two noise levels")
    cols: dict[str, list[float]] = {k: [] for k in PairSet.__dataclass_fields__}
    attempts = 0
    while len(cols["better"]) < n_pairs:
        attempts += 1
        if attempts > 100 * n_pairs + 1000:
            raise LerpError(f"could not draw pairs with |eta_i - eta_j| >= {min_eta_gap} from levels "
                            f"{levels.tolist()}")
        i, j = rng.integers(len(trajs), size=2)
        if abs(etas[i] - etas[j]) < min_eta_gap - 1e-9 or etas[i] == etas[j]:
            continue
        b, w = (i, j) if etas[i] < etas[j] else (j, i)
        # nominal snippet length: must fit in every episode that cannot be cut at a termination
        length = int(min([snippet_len, *(lengths[k] for k in (b, w) if not term[k])]))
        last_w = lengths[w] - 1 if term[w] else lengths[w] - length
        start_w = int(rng.integers(0, last_w + 1))
        last_b = lengths[b] - 1 if term[b] else lengths[b] - length
        lo = start_w if progress_prior and start_w <= last_b else 0
        start_b = int(rng.integers(lo, last_b + 1))
        for key, value in (("better", b), ("worse", w), ("start_better", start_b), ("start_worse", start_w),
                           ("length_better", min(length, lengths[b] - start_b)),
                           ("length_worse", min(length, lengths[w] - start_w)),
                           ("eta_better", etas[b]), ("eta_worse", etas[w]), ("member", member)):
            cols[key].append(value)
    ints = {"better", "worse", "start_better", "start_worse", "length_better", "length_worse", "member"}
    return PairSet(**{k: np.asarray(v, dtype=np.int64 if k in ints else np.float64) for k, v in cols.items()})


def similar_mask(eta_better: np.ndarray, eta_worse: np.ndarray, fraction: float = 1 / 6,
                 eta_floor: float = DEFAULT_ETA_FLOOR) -> np.ndarray:
    """The "similar" pairs of Figure 2: the ``fraction`` of pairs with the smallest |log eta_i - log eta_j|.

    Ties at the cut are broken by order (a stable sort), so exactly ``ceil(fraction * n)`` pairs are kept.
    """
    gap = np.abs(np.log(np.maximum(eta_worse, eta_floor)) - np.log(np.maximum(eta_better, eta_floor)))
    k = int(np.ceil(fraction * len(gap)))
    mask = np.zeros(len(gap), dtype=bool)
    mask[np.argsort(gap, kind="stable")[:k]] = True
    return mask
