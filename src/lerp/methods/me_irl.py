"""Deep sample-based ME-IRL (Ziebart et al. 2008; the partition function estimated from the current
policy's samples, as guided cost learning does): a reward of states (LERP's network) trained in turn
with PPO, :mod:`lerp.algorithms.adversarial`'s ``MaxEntDiscriminator``; one stage, ``me-irl``, as GAIL's. For
Table 2's ME-IRL column; the exact tabular version is :mod:`lerp.theory.maxent` (``lerp theory``)."""

from __future__ import annotations

from dataclasses import dataclass

from lerp.config import setting
from lerp.methods.gail import AdversarialOptions, adversarial_stage, smoke_options
from lerp.pipeline.method import Method


@dataclass(frozen=True)
class MaxEntOptions(AdversarialOptions):
    """ME-IRL's reward updates (its network: reward.hidden; PPO: ppo and rl.steps)."""

    updates: int = setting(AdversarialOptions.updates,
                           "reward Adam steps after every PPO rollout (GAIL's discriminator count)")
    batch_size: int = setting(AdversarialOptions.batch_size,
                              "transitions of each side (demonstrations, the policy's samples) per reward step")
    use_actions: bool = setting(False, "reward on (s_{t+1}, a_t); false (default): a reward of states, as LERP's")
    learning_rate: float = setting(1e-4, "reward Adam learning rate (LERP's reward: 1e-4)")


METHOD = Method("me-irl", "ME-IRL (Ziebart et al. 2008), deep and sample-based: the max-entropy likelihood with "
                "the partition function importance-sampled from the policy", ("demonstrator", "demos", "unseen",
                                                                              "bc", "rollouts", "pairs", "me-irl",
                                                                              "eval"),
                policy_stage="me-irl", reward_stage="me-irl", options=MaxEntOptions, preset_options=smoke_options,
                own_stages=(adversarial_stage("me-irl", "a reward trained by max-entropy IRL", MaxEntOptions),))
