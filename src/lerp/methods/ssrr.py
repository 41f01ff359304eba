"""SSRR (Chen, Paleja and Gombolay 2020): AIRL first, then noise injected into its policy, each rollout
scored by AIRL's reward g, a sigmoid fitted to score against noise, and a reward regressed on it
(:mod:`lerp.rewards.ssrr`); then PPO on that reward, as every method here.

Stages: the preference pipeline's demonstrator, demos, unseen, bc, rollouts and pairs (for the reward
analysis, as GAIL's), ``airl`` (:mod:`lerp.methods.airl`'s stage, with SSRR's options), ``ssrr_noise``
(the AIRL policy at ``rollouts.noise_levels``, ``rollouts.episodes_per_level`` each, eq. (10)'s noise:
a uniform action with probability eta, else a sample of the stochastic policy, as the reference),
``ssrr_reward`` (the regression, LERP's network and ensemble size), ``rl`` and ``eval``.

Where this differs from the reference (``CORE-Robotics-Lab/SSRR``): the reference trains its final
policy with SAC on the raw reward and ran Hopper without early termination; here PPO with the same
budget, settings and reward normalisation as every other method, on the tasks as they are.

This module declares the method, its settings and its stages; their code is :mod:`lerp.methods.ssrr_stages`
(and AIRL's, :mod:`lerp.methods.adversarial_stages`), imported when a stage runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from lerp.config import require_at_least_one, setting
from lerp.errors import LerpError
from lerp.methods.airl import AIRL_STAGE
from lerp.methods.gail import AIRLOptions
from lerp.pipeline.method import Method
from lerp.pipeline.stage import Stage


@dataclass(frozen=True)
class SSRROptions(AIRLOptions):
    """SSRR: its AIRL step (the discriminator options) and the regression (network: reward.hidden, ensemble)."""

    snippets: int = setting(5000, "snippets per ensemble member (reference: 5000)")
    min_len: int = setting(50, "shortest snippet (reference: 50)")
    max_len: int = setting(500, "snippet lengths are drawn below this (reference: 500)")
    scale: float = setting(10.0, "target of a snippet: sigmoid(eta) / T * L * scale (reference: 10)")
    l2: float = setting(0.1, "penalty on the sum of squared weights (reference script: 0.1)")
    reg_learning_rate: float = setting(1e-4, "regression Adam learning rate (reference: 1e-4)")
    reg_batch_size: int = setting(64, "snippets per regression step (reference: 64)")
    reg_updates: int = setting(3000, "regression steps per member (reference: 3000; quick preset: 1000, as LERP's)")

    def check(self) -> None:
        super().check()
        if not 1 <= self.min_len < self.max_len:
            raise LerpError(f"need 1 <= min_len < max_len, got {self.min_len}, {self.max_len}")
        require_at_least_one(self, "snippets", "reg_batch_size", "reg_updates")
        if not (self.scale > 0 and self.reg_learning_rate > 0 and self.l2 >= 0):
            raise LerpError(f"need scale > 0, reg_learning_rate > 0 and l2 >= 0, got {self.scale}, "
                            f"{self.reg_learning_rate}, {self.l2}")


def preset_options(preset: str, spec: Any) -> dict[str, Any]:
    if preset == "smoke":
        return {"batch_size": 64, "updates": 2, "snippets": 64, "min_len": 5, "max_len": 20, "reg_updates": 20,
                "reg_batch_size": 16}
    return {"reg_updates": 1000} if preset == "quick" else {}


NOISE_STAGE = Stage("ssrr_noise", "SSRR: noise-injected rollouts of the AIRL policy, scored by AIRL's reward, and "
                    "the sigmoid fitted to score against noise", "lerp.methods.ssrr_stages:noise", reads=("rollouts",),
                    inputs=("airl",), version=1)
REWARD_STAGE = Stage("ssrr_reward", "SSRR: the reward ensemble regressed on the fitted sigmoid",
                     "lerp.methods.ssrr_stages:reward",
                     reads=("reward.hidden", "reward.ensemble", "reward.ignore_obs", "method_options"),
                     inputs=("ssrr_noise", "pairs"),
                     version=1)
METHOD = Method("ssrr", "SSRR (Chen et al. 2020): AIRL, noise into its policy, a sigmoid of AIRL's score against "
                "noise, a reward regressed on it", ("demonstrator", "demos", "unseen", "bc", "rollouts", "pairs",
                                                    "airl", "ssrr_noise", "ssrr_reward", "rl", "eval"),
                reward_stage="ssrr_reward", options=SSRROptions, preset_options=preset_options,
                vector_only="its regression reward here is an MLP on flat states (the paper runs SSRR on MuJoCo "
                            "only)", builds_on="airl", own_stages=(AIRL_STAGE, NOISE_STAGE, REWARD_STAGE))
