"""Learned rewards: the model, preference objectives (a registry), training, what PPO optimises, the RL wrapper."""

from lerp.rewards.model import FrozenEnsemble, RewardModel
from lerp.rewards.objectives import get_objective, objectives, pair_weight, preference_loss

__all__ = ["FrozenEnsemble", "RewardModel", "get_objective", "objectives", "pair_weight", "preference_loss"]
