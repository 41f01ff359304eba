"""The reward normalisers by name (``rl.reward_norm``, ``--reward-norm``), each with what it does to a member's
output: the names a config is checked against. Their code is :mod:`lerp.rewards.normalizers`' (``NORMALIZERS``,
one factory for every name here), which imports Stable-Baselines3; this module imports nothing, so that config
validation (the command line's parser too) reads the names without it."""

from __future__ import annotations

REWARD_NORMS: dict[str, str] = {
    "scale": "divided by its std on the training data",
    "fixed": "minus its training mean, then divided by its std",
    "floor": "minus its mean on the noisiest rollouts, then divided by its std",
    "running": "running mean/std of the learner's states, clip 100 (D-REX)",
    "sigmoid": "sigmoid of the raw output (D-REX on Atari)",
    "sigmoid-fixed": "sigmoid of the output minus its training mean, divided by its std",
    "none": "the raw output",
    "softplus": "-log(1 - sigmoid(r)) of a discriminator's logit r (GAIL)",
}
"""Name -> what the normaliser does to a member's output (before the members are averaged)."""

__all__ = ["REWARD_NORMS"]
