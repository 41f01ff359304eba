"""SB3's MLP actor-critic with a leaner forward pass for the rollouts PPO collects.

PPO calls the policy once per vectorised step on a handful of observations, where the cost is torch's per-call
overhead, not arithmetic: every ``nn.Module`` call and the ``torch.distributions.Normal`` that SB3 builds
for every step. :class:`MlpActorCritic` computes the same tensors with the same operations in the same order,
the layers through ``F.linear`` and ``torch.tanh`` and the Gaussian's sample and log-density written out as
``Normal.rsample`` and ``Normal.log_prob`` compute them, so actions, values and log-probabilities are SB3's bit
for bit and the random stream is used identically (``tests/test_rl.py``). Anything else (a discrete action
space, state-dependent exploration, other activations) goes through SB3's own ``forward``. Training
(``evaluate_actions``) is SB3's.
"""

from __future__ import annotations

import math
from typing import Any

import torch
import torch.nn.functional as F
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.type_aliases import PyTorchObs
from torch import nn

_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))


def _plain(seq: nn.Module) -> bool:
    return all(isinstance(m, nn.Linear | nn.Tanh) for m in seq.children())


def _run(x: torch.Tensor, seq: nn.Module) -> torch.Tensor:
    for m in seq.children():
        x = F.linear(x, m.weight, m.bias) if isinstance(m, nn.Linear) else torch.tanh(x)
    return x


def _log_prob(actions: torch.Tensor, mean: torch.Tensor, std: torch.Tensor) -> torch.Tensor:
    """``Normal(mean, std).log_prob(actions)`` summed over the action's dimensions, in ``Normal.log_prob``'s
    operations and order (the std squared before its log is taken), so that its gradient is SB3's bit for bit."""
    var = std**2
    log_std = std.log()
    return (-((actions - mean) ** 2) / (2 * var) - log_std - _LOG_SQRT_2PI).sum(dim=1)


class MlpActorCritic(ActorCriticPolicy):
    """SB3's ``MlpPolicy`` (the same modules and parameters) whose ``forward`` and ``evaluate_actions`` skip the
    per-call overhead."""

    def _lean(self) -> bool:
        ex = self.mlp_extractor
        return (isinstance(self.action_dist, DiagGaussianDistribution) and not self.use_sde
                and self.share_features_extractor and _plain(ex.policy_net) and _plain(ex.value_net))

    def _latents(self, obs: PyTorchObs) -> tuple[torch.Tensor, torch.Tensor]:
        features: Any = self.extract_features(obs)  # one tensor: the features extractor is shared
        return _run(features, self.mlp_extractor.policy_net), _run(features, self.mlp_extractor.value_net)

    def _gaussian(self, latent_pi: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The action mean and std, as ``action_net`` and ``DiagGaussianDistribution.proba_distribution``."""
        action_net: Any = self.action_net
        mean = F.linear(latent_pi, action_net.weight, action_net.bias)
        return mean, torch.ones_like(mean) * self.log_std.exp()

    def _value(self, latent_vf: torch.Tensor) -> torch.Tensor:
        value_net: Any = self.value_net
        return F.linear(latent_vf, value_net.weight, value_net.bias)

    def evaluate_actions(self, obs: PyTorchObs, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor,
                                                                                torch.Tensor | None]:
        """Values, log-probabilities of ``actions`` and entropies: SB3's ``evaluate_actions``, the same nodes
        in the same order (the value head comes between the log-probability and the entropy)."""
        if not self._lean():
            return super().evaluate_actions(obs, actions)
        latent_pi, latent_vf = self._latents(obs)
        mean, std = self._gaussian(latent_pi)
        log_prob = _log_prob(actions, mean, std)
        values = self._value(latent_vf)
        entropy = (0.5 + 0.5 * math.log(2 * math.pi) + torch.log(std)).sum(dim=1)  # Normal.entropy
        return values, log_prob, entropy

    def forward(self, obs: torch.Tensor, deterministic: bool = False) -> tuple[torch.Tensor, torch.Tensor,
                                                                                 torch.Tensor]:
        if not self._lean():
            return super().forward(obs, deterministic)
        latent_pi, latent_vf = self._latents(obs)
        values = self._value(latent_vf)
        mean, std = self._gaussian(latent_pi)
        if deterministic:
            actions = mean
        else:  # Normal.rsample
            actions = mean + torch.empty(mean.shape, dtype=mean.dtype, device=mean.device).normal_() * std
        log_prob = _log_prob(actions, mean, std)
        space: Any = self.action_space
        return actions.reshape((-1, *space.shape)), values, log_prob
