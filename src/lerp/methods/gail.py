"""GAIL (Ho and Ermon 2016): PPO against a discriminator of the demonstrations' transitions.

Stages: the preference pipeline's demonstrator, demos, unseen, bc, rollouts and pairs (the last two only
for the reward analysis: the same held-out noise rollouts and test pairs as LERP, so Table 2 and Figure 2
compare like with like; with ``--reuse`` they are copied), then ``gail`` (the discriminator and PPO,
:mod:`lerp.algorithms.adversarial`), then eval. The discriminator's network is LERP's reward network
(``reward.hidden``), PPO's settings and budget are the learner's (``ppo``, ``rl.steps``), the ground truth
is hidden from the learner. Settings follow the ``imitation`` library's defaults
(``imitation/scripts/config/train_adversarial.py``: 4 discriminator steps per rollout, 1024 transitions a
side, Adam at torch's default 1e-3).

This module declares the method, its settings and its stage (shared with AIRL and ME-IRL:
:func:`adversarial_stage`); the stage's code is :mod:`lerp.methods.adversarial_stages`, imported when it runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from lerp.config import require_at_least_one, setting
from lerp.envs import families
from lerp.errors import LerpError
from lerp.pipeline.method import Method
from lerp.pipeline.stage import Stage


@dataclass(frozen=True)
class AdversarialOptions:
    """The discriminator of GAIL/AIRL (its network: reward.hidden; PPO: ppo and rl.steps)."""

    use_actions: bool = setting(True, "discriminator on (s_{t+1}, a_t); false: on s_{t+1} only")
    updates: int = setting(4, "discriminator Adam steps after every PPO rollout (imitation: 4)")
    batch_size: int = setting(1024, "transitions of each side per discriminator step (imitation: 1024)")
    learning_rate: float = setting(1e-3, "discriminator Adam learning rate (imitation: 1e-3)")
    precision: str = setting("float32", "arithmetic of the discriminator's updates: float32, bfloat16 (torch autocast "
                             "of its network; weights, loss and Adam float32) or auto (bfloat16 where the CPU does "
                             "it natively; the Atari presets)", added=True)

    def check(self) -> None:
        require_at_least_one(self, "updates", "batch_size")
        if not self.learning_rate > 0:
            raise LerpError(f"learning_rate must be positive, got {self.learning_rate}")
        if self.precision not in ("float32", "bfloat16", "auto"):
            raise LerpError(f"unknown precision {self.precision!r}; choose float32, bfloat16 or auto")


@dataclass(frozen=True)
class AIRLOptions(AdversarialOptions):
    """The discriminator of AIRL, f = g(s') + gamma h(s') - h(s) (g and h: reward.hidden; PPO: ppo, rl.steps)."""

    use_actions: bool = setting(False, "g on (s_{t+1}, a_t); false (default): a reward of states, as LERP's and "
                           "SSRR's state-only AIRL")
    learner_reward: str = setting("softplus", "the learner's reward: softplus (-log(1 - D), never negative) or f (as "
                             "the imitation library; its learner falls at once on Hopper)")

    def check(self) -> None:
        super().check()
        if self.learner_reward not in ("softplus", "f"):
            raise LerpError(f"learner_reward must be softplus or f, got {self.learner_reward!r}")


def smoke_options(preset: str, spec: Any) -> dict[str, Any]:
    """Smaller discriminator steps at the smoke preset; on image observations a discriminator of states
    (the reward CNN reads frames only)."""
    out: dict[str, Any] = {"batch_size": 64, "updates": 2} if preset == "smoke" else {}
    if families()[spec.family].image_observations:  # and its updates in bfloat16, as the learned reward's on frames
        out.update(use_actions=False, precision="auto")
    return out


def adversarial_stage(kind: str, against: str, options: type | None = None) -> Stage:
    """The stage named ``kind`` (``"gail"``, ``"airl"`` or ``"me-irl"``: the kind of
    :class:`~lerp.algorithms.adversarial.GAILDiscriminator`, ``AIRLDiscriminator`` or ``MaxEntDiscriminator``)
    that trains the discriminator and PPO together, "PPO against ``against``"; it reads the method options of
    ``options`` only (AIRL's stage is SSRR's first step too: an SSRR run reuses a finished AIRL run's ``airl``
    stage with ``--reuse``). Its code is :mod:`lerp.methods.adversarial_stages`' function of that kind."""
    return Stage(kind, f"{kind.upper()}: PPO against {against} (the ground truth hidden)",
                 f"lerp.methods.adversarial_stages:{kind.replace('-', '_')}",
                 reads=("ppo", "rl", "reward.hidden", "method_options", "eval.deterministic", "eval.max_steps"),
                 inputs=("demos", "pairs", "@init"), version=1, option_fields=options)


STAGES = ("demonstrator", "demos", "unseen", "bc", "rollouts", "pairs", "gail", "eval")
METHOD = Method("gail", "GAIL (Ho and Ermon 2016): PPO against a discriminator of demonstration transitions, "
                "reward -log(1 - D)", STAGES, policy_stage="gail", reward_stage="gail", options=AdversarialOptions,
                preset_options=smoke_options, defaults=(("rl", "reward_norm", "softplus"),),
                own_stages=(adversarial_stage("gail", "a discriminator of the demonstrations", AdversarialOptions),))
