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

The networks are MLPs of the reward's hidden sizes for vector observations; for frame stacks
(:class:`FrameCVAE`, Atari, as the reference) convolutional: the encoder reads the stack and the next
frame as channels, the decoder predicts the next frame from a convolutional code of the stack and the
latent, with transposed convolutions; frames scaled to [0, 1] with the game's score rows zeroed, so that
the error does not pay for the score changing.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from lerp.data.transitions import IndexedTransitions, Transitions, states
from lerp.envs.base import action_features, is_discrete, pays_control_cost
from lerp.nets import mlp
from lerp.nets.cnn import kept_rows
from lerp.progress import progress


class _CVAEObjective(nn.Module):
    """The loss and the intrinsic reward of the module docstring, for a network that provides ``encode``,
    ``decode`` and ``_target`` (what ``decode`` predicts of s'), and ``discrete``."""

    discrete: bool

    def encode(self, s: Any, s_next: Any) -> tuple[torch.Tensor, torch.Tensor]:
        raise NotImplementedError

    def decode(self, code: torch.Tensor, s: Any) -> torch.Tensor:
        raise NotImplementedError

    def _target(self, s_next: Any) -> torch.Tensor:
        raise NotImplementedError

    def loss(self, s: np.ndarray, acts: np.ndarray, s_next: np.ndarray, kl_weight: float, action_weight: float
             ) -> tuple[torch.Tensor, dict[str, float]]:
        mu, logvar = self.encode(s, s_next)
        z = mu + torch.randn_like(mu) * (0.5 * logvar).exp()
        recon = F.mse_loss(self.decode(z, s), self._target(s_next))
        kl = (-0.5 * (1 + logvar - mu ** 2 - logvar.exp()).sum(1)).mean()
        a = torch.as_tensor(acts, dtype=torch.float32)
        act = F.cross_entropy(mu, a.argmax(1)) if self.discrete else F.mse_loss(mu, a)
        total = recon + kl_weight * kl + action_weight * act
        return total, {"recon": float(recon.detach()), "kl": float(kl.detach()), "action": float(act.detach())}

    def intrinsic(self, s: np.ndarray, act_features: np.ndarray, s_next: np.ndarray) -> np.ndarray:
        """r(s, a, s'): the prediction error of s' from the action taken, per transition [N]."""
        with torch.no_grad():
            pred = self.decode(torch.as_tensor(act_features, dtype=torch.float32), s)
            return ((pred - self._target(s_next)) ** 2).mean(1).numpy().astype(np.float64)


class CVAE(_CVAEObjective):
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

    def _target(self, s_next: Any) -> torch.Tensor:
        return self._z(s_next)


def train_cvae(s: np.ndarray, acts: np.ndarray, s_next: np.ndarray, act_space: Any, hidden: Sequence[int],
               updates: int, batch_size: int, learning_rate: float, kl_weight: float, action_weight: float,
               seed: int, show_progress: bool = True, frame_mask: Sequence[Sequence[int]] = ()
               ) -> tuple[CVAE | FrameCVAE, list[dict[str, float]]]:
    """Train the CVAE on transitions (s, a, s'); actions as the env gives them. Frame stacks (uint8
    [N, C, H, W]) get :class:`FrameCVAE` (``hidden`` does not apply; ``frame_mask`` rows are zeroed)."""
    feats = action_features(act_space, acts).astype(np.float32)
    tr = Transitions(s, feats, s_next, np.zeros(len(s), dtype=bool))
    return train_cvae_on(tr, act_space, hidden, updates, batch_size, learning_rate, kl_weight, action_weight, seed,
                         show_progress, frame_mask)


def train_cvae_on(tr: Transitions | IndexedTransitions, act_space: Any, hidden: Sequence[int], updates: int,
                  batch_size: int, learning_rate: float, kl_weight: float, action_weight: float, seed: int,
                  show_progress: bool = True, frame_mask: Sequence[Sequence[int]] = ()
                  ) -> tuple[CVAE | FrameCVAE, list[dict[str, float]]]:
    """:func:`train_cvae` on transitions ``tr`` (``acts`` their action features), each batch drawn with
    ``take``: on :meth:`Transitions.of`'s indexed states no array of the s' is ever built."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    shape = tr.states.shape if isinstance(tr, IndexedTransitions) else tr.obs.shape
    model: CVAE | FrameCVAE
    if len(shape) == 4:
        model = FrameCVAE(shape[1], tr.acts.shape[1], is_discrete(act_space), frame_mask)
    else:
        s = tr.obs  # the s_t of the transitions, for the standardisation (vectors: small)
        model = CVAE(shape[1], tr.acts.shape[1], hidden, s.mean(0), s.std(0) + 1e-6, is_discrete(act_space))
    opt = torch.optim.Adam(model.parameters(), lr=learning_rate)
    history = []
    with progress(updates, "giril cvae", "update", disable=not show_progress) as bar:
        for u in range(1, updates + 1):
            b = tr.take(rng.integers(len(tr), size=min(batch_size, len(tr))))
            loss, parts = model.loss(b.obs, b.acts, b.next_obs, kl_weight, action_weight)
            opt.zero_grad()
            loss.backward()
            opt.step()
            bar.update(1)
            if u % 100 == 0 or u == updates:
                history.append({"update": u, "loss": float(loss.detach()), **parts})
    return model.eval(), history


class FrameCVAE(_CVAEObjective):
    """The CVAE on frame stacks [N, C, 84, 84] (uint8): q(z | s, newest frame of s') and p(newest frame of
    s' | z, s); the same interface as :class:`CVAE`."""

    def __init__(self, channels: int, latent: int, discrete: bool, frame_mask: Sequence[Sequence[int]] = ()
                 ) -> None:
        super().__init__()
        self.latent, self.discrete = latent, discrete
        self.frame_mask = tuple((int(a), int(b)) for a, b in frame_mask)
        self.keep = kept_rows((84, 84), self.frame_mask)

        def trunk(c: int) -> nn.Sequential:  # the Nature CNN's convolutions: 84x84 -> 64 x 7 x 7
            return nn.Sequential(nn.Conv2d(c, 32, 8, stride=4), nn.ReLU(), nn.Conv2d(32, 64, 4, stride=2), nn.ReLU(),
                                 nn.Conv2d(64, 64, 3, stride=1), nn.ReLU(), nn.Flatten())
        self.encoder = nn.Sequential(trunk(channels + 1), nn.Linear(3136, 512), nn.ReLU(), nn.Linear(512, 2 * latent))
        self.state_code = nn.Sequential(trunk(channels), nn.Linear(3136, 512), nn.ReLU())
        self.decoder_in = nn.Sequential(nn.Linear(512 + latent, 3136), nn.ReLU())
        self.decoder = nn.Sequential(  # 64 x 7 x 7 -> 1 x 84 x 84, the Nature CNN's convolutions transposed
            nn.ConvTranspose2d(64, 64, 3, stride=1), nn.ReLU(), nn.ConvTranspose2d(64, 32, 4, stride=2), nn.ReLU(),
            nn.ConvTranspose2d(32, 1, 8, stride=4))

    def _z(self, s: Any) -> torch.Tensor:
        return torch.as_tensor(np.asarray(s)).to(torch.float32, copy=True).div_(255.0).mul_(self.keep)  # in place

    def encode(self, s: Any, s_next: Any) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.cat([self._z(s), self._z(s_next)[:, -1:]], dim=1)
        mu, logvar = self.encoder(x).chunk(2, dim=1)
        return mu, logvar.clamp(-10.0, 10.0)

    def decode(self, code: torch.Tensor, s: Any) -> torch.Tensor:
        """The predicted newest frame of s' [N, 84 * 84] (scaled, masked) from a latent and a stack."""
        h = self.decoder_in(torch.cat([self.state_code(self._z(s)), code], dim=1)).reshape(-1, 64, 7, 7)
        return (self.decoder(h)[:, 0] * self.keep).flatten(1)

    def _target(self, s_next: Any) -> torch.Tensor:
        return self._z(s_next)[:, -1].flatten(1)


class IntrinsicReward:
    """The learner's reward of a step: the CVAE's prediction error (for :class:`RewardVecEnv`'s
    ``reward_fn``), minus the task's known control penalty as every learner here pays it."""

    def __init__(self, model: CVAE | FrameCVAE, act_space: Any, ctrl_cost: float = 0.0) -> None:
        self.model, self.act_space, self.ctrl_cost = model, act_space, ctrl_cost

    def __call__(self, obs: np.ndarray, acts: np.ndarray, next_obs: np.ndarray, dones: np.ndarray) -> np.ndarray:
        out = self.model.intrinsic(states(obs), action_features(self.act_space, acts), states(next_obs))
        if self.ctrl_cost and pays_control_cost(self.act_space):
            out = out - self.ctrl_cost * np.square(acts).sum(axis=1)
        return out
