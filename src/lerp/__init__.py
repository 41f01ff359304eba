"""lerp: learning noise-induced reward functions from suboptimal demonstrations.

Public API: :func:`preference_loss` (eqs. 11 and 14), :class:`RewardModel`, the trajectory format
(:mod:`lerp.data.trajectories`), configs (:func:`resolve`), the registries of tasks, methods and
objectives, and :func:`lerp.pipeline.run_all`; for other tools: a run's learned reward as a gymnasium wrapper
(:class:`LearnedReward`, :class:`LearnedRewardVector`, :func:`learned_reward_env`: :mod:`lerp.wrappers`) and its
learner as a Stable-Baselines3 policy (:func:`load_sb3_policy`: :mod:`lerp.sb3`).

The names are imported on first use (PEP 562), so that ``import lerp.cli`` (the command line's parser) does
not import torch.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from lerp.config import Config, resolve
    from lerp.data.pairs import make_pairs
    from lerp.data.trajectories import Trajectory
    from lerp.errors import LerpError
    from lerp.rewards.model import RewardModel
    from lerp.rewards.objectives import pair_weight, preference_loss
    from lerp.sb3 import load_sb3_policy
    from lerp.wrappers import LearnedReward, LearnedRewardVector, learned_reward_env, reward_source

_WHERE = {"Config": "lerp.config", "resolve": "lerp.config", "make_pairs": "lerp.data.pairs",
          "Trajectory": "lerp.data.trajectories", "LerpError": "lerp.errors", "RewardModel": "lerp.rewards.model",
          "pair_weight": "lerp.rewards.objectives", "preference_loss": "lerp.rewards.objectives",
          "LearnedReward": "lerp.wrappers", "LearnedRewardVector": "lerp.wrappers",
          "learned_reward_env": "lerp.wrappers", "reward_source": "lerp.wrappers", "load_sb3_policy": "lerp.sb3"}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(_WHERE[name]), name)
    raise AttributeError(f"module 'lerp' has no attribute {name!r}")


__all__ = ["Config", "LearnedReward", "LearnedRewardVector", "LerpError", "RewardModel", "Trajectory",
           "learned_reward_env", "load_sb3_policy", "make_pairs", "pair_weight", "preference_loss", "resolve",
           "reward_source"]
__version__ = "0.2.0"
