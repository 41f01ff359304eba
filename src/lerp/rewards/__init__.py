"""Learned rewards: the model, preference objectives (a registry), training, what PPO optimises, the RL wrapper.

The names are imported on first use (PEP 562): the objectives' registry is read by the command line's parser,
which imports no torch."""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from lerp.rewards.model import FrozenEnsemble, RewardModel
    from lerp.rewards.objectives import get_objective, objectives, pair_weight, preference_loss

_WHERE = {"FrozenEnsemble": "lerp.rewards.model", "RewardModel": "lerp.rewards.model",
          "get_objective": "lerp.rewards.objectives", "objectives": "lerp.rewards.objectives",
          "pair_weight": "lerp.rewards.objectives", "preference_loss": "lerp.rewards.objectives"}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(_WHERE[name]), name)
    raise AttributeError(f"module 'lerp.rewards' has no attribute {name!r}")


__all__ = ["FrozenEnsemble", "RewardModel", "get_objective", "objectives", "pair_weight", "preference_loss"]
