"""AIRL (Fu, Luo and Levine 2018): the discriminator's logit f(s, a, s') - log pi(a|s), with
f = g(s') + gamma h(s') - h(s); g is the recovered reward (a reward of states by default, as SSRR's
state-only AIRL), h a shaping potential. One stage, ``airl``, as GAIL's (:mod:`lerp.methods.gail`); the
learner is rewarded with f, as in the ``imitation`` library; the analysis reads g."""

from __future__ import annotations

from lerp.methods.gail import AIRLOptions, adversarial_stage, smoke_options
from lerp.pipeline.method import Method

AIRL_STAGE = adversarial_stage("airl", "a discriminator of the demonstrations", AIRLOptions)
"""The ``airl`` stage, also SSRR's first step (:mod:`lerp.methods.ssrr`)."""
METHOD = Method("airl", "AIRL (Fu et al. 2018): adversarial IRL, the shaping-free reward g(s') recovered; its "
                "policy trained with f", ("demonstrator", "demos", "unseen", "bc", "rollouts", "pairs", "airl", "eval"),
                policy_stage="airl", reward_stage="airl", options=AIRLOptions, preset_options=smoke_options,
                own_stages=(AIRL_STAGE,))
