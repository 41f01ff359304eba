"""Preference objectives: the per-pair weight inside the Bradley-Terry likelihood, as a registry.

The objectives (the paper's eqs. 11 and 14, the LERP-L variant and the LESS baseline) differ only in the
weight ``w`` that multiplies the difference of predicted snippet returns::

    loss(pair) = -log sigmoid(w * (R_better - R_worse))

==========  ======================================================  ================================
objective   weight w                                                source
==========  ======================================================  ================================
drex        1                                                       eq. (11), D-REX
lerp        1 / sqrt(log eta_worse - log eta_better)                eq. (14), Corollary 1
lerp-l      |eta_worse - eta_better|                                LERP-L ("linear modified")
less        1 / sqrt(max(d / d_median, 0.05))                       LESS, :mod:`lerp.rewards.less`
==========  ======================================================  ================================

The "better" snippet is the one produced with *less* noise. Eq. (14) as printed assumes
eta_i > eta_j and yet puts tau_i (the noisier one) first; the reading consistent with eq. (11),
with the ranking assumption J(tau_i) <= J(tau_j) for eta_i >= eta_j, and with the LERP-L paragraph
(which writes |log eta_i - log eta_j|) prefers the less noisy snippet, and that is what we do.

eta = 0 is one of the paper's levels and log 0 = -inf, which would give the pair weight 0 (LERP)
whatever the other level. Every eta is therefore raised to ``eta_floor`` (default 0.01) before the
logarithm; the floor is part of the reward config and recorded with every run.

A new objective is one file that builds an :class:`Objective` and a line in ``_PLUGINS``.
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from lerp.data.pairs import DEFAULT_ETA_FLOOR, PairSet
from lerp.data.trajectories import Trajectory
from lerp.errors import LerpError

if TYPE_CHECKING:  # torch is imported where a weight is computed: the registry is read without it
    import torch


@dataclass(frozen=True)
class PairContext:
    """What a weight may depend on, per pair: the noise labels, the floor, and for objectives that need
    it the (scaled) feature distance of the two snippets."""

    eta_better: torch.Tensor
    eta_worse: torch.Tensor
    eta_floor: float = DEFAULT_ETA_FLOOR
    distance: torch.Tensor | None = None


@dataclass(frozen=True)
class Objective:
    """A preference objective: its name, a line for ``lerp methods``, and the weight of eq. (11)/(14)."""

    name: str
    summary: str
    weight: Callable[[PairContext], torch.Tensor]
    needs_eta_order: bool = True
    """Every pair must have eta_worse > eta_better (all but D-REX read the gap)."""
    pair_distances: Callable[[Sequence[Trajectory], dict[str, PairSet], Any], dict[str, np.ndarray]] | None = None
    """For weights of snippet features: per split, the distance of each pair's two snippets (scaled)."""


def _drex(ctx: PairContext) -> torch.Tensor:
    import torch

    return torch.ones_like(ctx.eta_better)


def _lerp(ctx: PairContext) -> torch.Tensor:
    import torch

    if not 0.0 < ctx.eta_floor < 1.0:
        raise LerpError(f"eta_floor must lie in (0, 1), got {ctx.eta_floor}")
    gap = torch.log(ctx.eta_worse.clamp_min(ctx.eta_floor)) - torch.log(ctx.eta_better.clamp_min(ctx.eta_floor))
    if not (gap > 0).all():
        raise LerpError(f"a pair has both noise levels at or below eta_floor={ctx.eta_floor}; their LERP "
                        "weight is undefined (lower the floor or drop such pairs)")
    return 1.0 / torch.sqrt(gap)


def _lerp_l(ctx: PairContext) -> torch.Tensor:
    return ctx.eta_worse - ctx.eta_better


_BUILTIN = [
    Objective("drex", "D-REX, eq. (11): Bradley-Terry on noise-ranked snippet pairs, every pair weight 1",
              _drex, needs_eta_order=False),
    Objective("lerp", "LERP, eq. (14): pair weight 1/sqrt(log eta_worse - log eta_better) (Corollary 1)", _lerp),
    Objective("lerp-l", "LERP-L: the linear variant, pair weight eta_worse - eta_better", _lerp_l),
]
_PLUGINS = ("lerp.rewards.less",)


@functools.cache
def objectives() -> dict[str, Objective]:
    """Every registered objective by name (plugin modules define ``OBJECTIVE``)."""
    out = {o.name: o for o in _BUILTIN}
    for mod in _PLUGINS:
        obj: Objective = importlib.import_module(mod).OBJECTIVE
        out[obj.name] = obj
    return out


def get_objective(name: str) -> Objective:
    known = objectives()
    if name not in known:
        raise LerpError(f"unknown objective {name!r}; choose one of {', '.join(known)}")
    return known[name]


def pair_weight(eta_better: torch.Tensor, eta_worse: torch.Tensor, objective: str,
                eta_floor: float = DEFAULT_ETA_FLOOR, distance: torch.Tensor | None = None) -> torch.Tensor:
    """The objective's weight w for each pair (see the module docstring)."""
    import torch

    obj = get_objective(objective)
    for name, eta in (("eta_better", eta_better), ("eta_worse", eta_worse)):
        if torch.isnan(eta).any() or (eta < 0).any() or (eta > 1).any():
            raise LerpError(f"{name} must lie in [0, 1]")
    if obj.needs_eta_order and not (eta_worse > eta_better).all():
        raise LerpError("every pair needs eta_worse > eta_better (the better snippet is the less noisy one)")
    if obj.pair_distances is not None and distance is None:
        raise LerpError(f"objective {objective!r} weighs pairs by their snippets' feature distance: pass distance")
    return obj.weight(PairContext(eta_better, eta_worse, eta_floor, distance))


def preference_loss(return_better: torch.Tensor | np.ndarray, return_worse: torch.Tensor | np.ndarray,
                    eta_better: torch.Tensor | np.ndarray, eta_worse: torch.Tensor | np.ndarray,
                    objective: str = "lerp", eta_floor: float = DEFAULT_ETA_FLOOR,
                    distance: torch.Tensor | np.ndarray | None = None) -> torch.Tensor | np.ndarray:
    """Per-pair loss -log sigmoid(w * (R_better - R_worse)) of eq. (11) (drex), eq. (14) (lerp), LERP-L, LESS.

    ``return_better``/``return_worse`` are the predicted (summed) rewards of the less and the more
    noisy snippet, ``eta_*`` their noise levels. Returns a tensor (or an array, for array inputs)
    of the same shape, differentiable in the returns. With w = 1 this is the softmax cross-entropy
    of eq. (11); with w = 1/sqrt(log eta_worse - log eta_better) it is the negative summand of
    eq. (14) read with the less noisy snippet preferred; eta values are floored at ``eta_floor``
    before the log. ``distance`` is the scaled snippet feature distance that LESS's weight reads.
    """
    import torch
    import torch.nn.functional as F

    as_numpy = isinstance(return_better, np.ndarray)
    rb, rw, eb, ew = (torch.as_tensor(v, dtype=torch.float64 if as_numpy else None)
                      for v in (return_better, return_worse, eta_better, eta_worse))
    if rb.shape != rw.shape:
        raise LerpError(f"return_better has shape {tuple(rb.shape)} but return_worse {tuple(rw.shape)}")
    dist = None if distance is None else torch.as_tensor(distance).to(rb.dtype)
    w = pair_weight(eb.to(rb.dtype), ew.to(rb.dtype), objective, eta_floor, dist)
    loss = F.softplus(-w * (rb - rw))  # = -log sigmoid(w * (rb - rw)), numerically stable
    return loss.numpy() if as_numpy else loss
