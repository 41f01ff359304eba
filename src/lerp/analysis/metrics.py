"""Reward-inference metrics (Table 2 and Figure 2 of the paper): :mod:`lerp.rewards.metrics`, where the reward
stage computes them, importable from here too."""

from lerp.rewards.metrics import correlation, preference_accuracy, reward_metrics, snippet_sums

__all__ = ["correlation", "preference_accuracy", "reward_metrics", "snippet_sums"]
