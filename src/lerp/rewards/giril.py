"""GIRIL (Yu, Lyu and Tsang 2020): a curiosity reward from a conditional VAE of the demonstrations.

The encoder q(z | s, s') reads a transition and outputs a Gaussian latent with as many dimensions as the
action has (the latent plays the action); the decoder p(s' | z, s) predicts the next state from the
latent and the state. Trained on the demonstrations' transitions with

    L = MSE(s'_hat, s') + kl_weight * KL(q(z|s, s') || N(0, I)) + action_weight * A(mu, a),

A the cross-entropy of the latent's mean read as logits (discrete actions, the reference's) or the
squared error to the action (continuous actions: our extension; the reference, ``xingruiyu/GIRIL``, is
Atari only). The learner's intrinsic reward is the decoder's prediction error with the action it took,
r(s, a, s') = mean_i (Dec(a, s)_i - s'_i)^2 on standardised states, per transition (the reference
averaged it over its parallel environments, a slip not copied here); VecNormalize then divides it by
the running std of the discounted return, as the reference's RND-style filter does.

The networks are MLPs of the reward's hidden sizes for vector observations.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from lerp.envs.base import action_features, is_discrete, pays_control_cost
from lerp.nets import mlp
from lerp.progress import progress


class CVAE(nn.Module):
    """q(z | s, s') and p(s' | z, s) on standardised states; z has ``latent`` dimensions."""

    def __init__(self, obs_dim: int, latent: int, hidden: Sequence[int], mean: np.ndarray, std: np.ndarray,
                 discrete: bool) -> None:
        super().__init__()
        self.obs_dim, self.latent, self.discrete = obs_dim, latent, discrete
        self.encoder = mlp(2 * obs_dim, hidden, 2 * latent)
        self.decoder = mlp(obs_dim + latent, hidden, obs_dim)
        self.mean = torch.as_tensor(mean, dtype=torch.float32)
        self.std = torch.as_tensor(std, dtype=torch.float32)

    def _z(self, s: np.ndarray | torch.Tensor) -> torch.Tensor:
        return (torch.as_tensor(s, dtype=torch.float32) - self.mean) / self.std

    def encode(self, s: Any, s_next: Any) -> tuple[torch.Tensor, torch.Tensor]:
        mu, logvar = self.encoder(torch.cat([self._z(s), self._z(s_next)], dim=1)).chunk(2, dim=1)
        return mu, logvar.clamp(-10.0, 10.0)

    def decode(self, code: torch.Tensor, s: Any) -> torch.Tensor:
        """The predicted standardised s' of a latent (or an action's code) and a state."""
        return self.decoder(torch.cat([self._z(s), code], dim=1))

    def loss(self, s: np.ndarray, acts: np.ndarray, s_next: np.ndarray, kl_weight: float, action_weight: float
             ) -> tuple[torch.Tensor, dict[str, float]]:
        mu, logvar = self.encode(s, s_next)
        z = mu + torch.randn_like(mu) * (0.5 * logvar).exp()
        recon = F.mse_loss(self.decode(z, s), self._z(s_next))
        kl = (-0.5 * (1 + logvar - mu ** 2 - logvar.exp()).sum(1)).mean()
        a = torch.as_tensor(acts, dtype=torch.float32)
        act = F.cross_entropy(mu, a.argmax(1)) if self.discrete else F.mse_loss(mu, a)
        total = recon + kl_weight * kl + action_weight * act
        return total, {"recon": float(recon.detach()), "kl": float(kl.detach()), "action": float(act.detach())}

    def intrinsic(self, s: np.ndarray, act_features: np.ndarray, s_next: np.ndarray) -> np.ndarray:
        """r(s, a, s'): the prediction error of s' from the action taken, per transition [N]."""
        with torch.no_grad():
            pred = self.decode(torch.as_tensor(act_features, dtype=torch.float32), s)
            return ((pred - self._z(s_next)) ** 2).mean(1).numpy().astype(np.float64)


def train_cvae(s: np.ndarray, acts: np.ndarray, s_next: np.ndarray, act_space: Any, hidden: Sequence[int],
               updates: int, batch_size: int, learning_rate: float, kl_weight: float, action_weight: float,
               seed: int, show_progress: bool = True) -> tuple[CVAE, list[dict[str, float]]]:
    """Train the CVAE on transitions (s, a, s'); actions as the env gives them."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    feats = action_features(act_space, acts).astype(np.float32)
    model = CVAE(s.shape[1], feats.shape[1], hidden, s.mean(0), s.std(0) + 1e-6, is_discrete(act_space))
    opt = torch.optim.Adam(model.parameters(), lr=learning_rate)
    history = []
    with progress(updates, "giril cvae", "update", disable=not show_progress) as bar:
        for u in range(1, updates + 1):
            rows = rng.integers(len(s), size=min(batch_size, len(s)))
            loss, parts = model.loss(s[rows], feats[rows], s_next[rows], kl_weight, action_weight)
            opt.zero_grad()
            loss.backward()
            opt.step()
            bar.update(1)
            if u % 100 == 0 or u == updates:
                history.append({"update": u, "loss": float(loss.detach()), **parts})
    return model.eval(), history


class IntrinsicReward:
    """The learner's reward of a step: the CVAE's prediction error (for :class:`RewardVecEnv`'s
    ``reward_fn``), minus the task's known control penalty as every learner here pays it."""

    def __init__(self, model: CVAE, act_space: Any, ctrl_cost: float = 0.0) -> None:
        self.model, self.act_space, self.ctrl_cost = model, act_space, ctrl_cost

    def __call__(self, obs: np.ndarray, acts: np.ndarray, next_obs: np.ndarray, dones: np.ndarray) -> np.ndarray:
        n = len(obs)
        out = self.model.intrinsic(obs.reshape(n, -1), action_features(self.act_space, acts),
                                   next_obs.reshape(n, -1))
        if self.ctrl_cost and pays_control_cost(self.act_space):
            out = out - self.ctrl_cost * np.square(acts).sum(axis=1)
        return out
