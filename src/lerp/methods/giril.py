"""GIRIL (Yu, Lyu and Tsang 2020): PPO on the curiosity reward of a conditional VAE of the demonstrations
(:mod:`lerp.rewards.giril`). Stages: demonstrator, demos, unseen, bc, then ``giril`` (the CVAE on the
demonstrations' transitions, then PPO on its prediction error with the learner's budget and settings,
the ground truth hidden), then eval. Its reward reads (s, a, s'), not the state alone, so it has no
reward stage for ``lerp analyze`` (the paper's Table 2 has no GIRIL column either).

This module declares the method, its settings and its stage; the stage's code is :mod:`lerp.methods.giril_stages`,
imported when it runs."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from lerp.config import require_at_least_one, setting
from lerp.envs import families
from lerp.errors import LerpError
from lerp.pipeline.method import Method
from lerp.pipeline.stage import Stage


@dataclass(frozen=True)
class GIRILOptions:
    """GIRIL's conditional VAE (its MLPs: reward.hidden; PPO: ppo and rl.steps)."""

    updates: int = setting(5000, "Adam steps of the CVAE on the demonstrations")
    batch_size: int = setting(256, "transitions per step")
    learning_rate: float = setting(1e-3, "Adam learning rate (reference, on images: 3e-5; Atari presets: 1e-4)")
    kl_weight: float = setting(1.0, "weight of the KL term (reference: 1)")
    action_weight: float = setting(100.0, "weight of the latent-is-the-action term (reference: 100)")

    def check(self) -> None:
        require_at_least_one(self, "updates", "batch_size")
        if not (self.learning_rate > 0 and self.kl_weight >= 0 and self.action_weight >= 0):
            raise LerpError(f"need learning_rate > 0, kl_weight >= 0 and action_weight >= 0, got {self.learning_rate}, "
                            f"{self.kl_weight}, {self.action_weight}")


def preset_options(preset: str, spec: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if families()[spec.family].image_observations:  # a convolutional VAE: smaller steps, smaller batches
        out = {"learning_rate": 1e-4, "batch_size": 32}
    if preset == "smoke":
        out.update(updates=20 if out else 50, batch_size=16 if out else 64)
    return out


STAGE = Stage("giril", "GIRIL: a conditional VAE of the demonstrations, then PPO on its prediction error (the "
              "ground truth hidden)", "lerp.methods.giril_stages:train",
              reads=("ppo", "rl", "reward.hidden", "method_options", "eval.deterministic", "eval.max_steps"),
              inputs=("demos", "@init"), version=2)
METHOD = Method("giril", "GIRIL (Yu et al. 2020): PPO on the curiosity reward of a conditional VAE of the "
                "demonstrations", ("demonstrator", "demos", "unseen", "bc", "giril", "eval"),
                policy_stage="giril", reward_stage=None, options=GIRILOptions, preset_options=preset_options,
                own_stages=(STAGE,))
