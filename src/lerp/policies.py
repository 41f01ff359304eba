"""Policies that act on batches of observations: BC, a saved PPO agent, random, and noise injection.

Every policy maps ``obs`` [N, D] to actions [N, A] inside the action bounds and draws any randomness
from an explicit :class:`numpy.random.Generator`, so rollouts are reproducible from a seed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch
from gymnasium import spaces

from lerp.errors import LerpError
from lerp.nets import load_module, mlp, save_module


class Policy(Protocol):
    def act(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray: ...


class RandomPolicy:
    """Uniform actions in the bounds: the paper's 'Random' row and U in eq. (10)."""

    def __init__(self, low: np.ndarray, high: np.ndarray) -> None:
        self.low, self.high = low, high

    def act(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return rng.uniform(self.low, self.high, size=(len(obs), len(self.low))).astype(np.float32)


class NoisyPolicy:
    """Eq. (10): pi_eta(a|s) = eta U(a) + (1 - eta) pi_0(a|s), i.e. epsilon-greedy with epsilon = eta."""

    def __init__(self, base: Policy, eta: float, low: np.ndarray, high: np.ndarray) -> None:
        if not 0.0 <= eta <= 1.0:
            raise LerpError(f"noise level eta={eta} is outside [0, 1]")
        self.base, self.eta, self.uniform = base, eta, RandomPolicy(low, high)

    def act(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        acts = self.base.act(obs, rng)
        noisy = rng.random(len(obs)) < self.eta
        if noisy.any():
            acts = acts.copy()
            acts[noisy] = self.uniform.act(obs[noisy], rng)
        return acts


class BCPolicy:
    """Deterministic MLP policy fitted by behavioural cloning; inputs standardised, outputs clipped."""

    def __init__(self, net: torch.nn.Module, obs_mean: np.ndarray, obs_std: np.ndarray,
                 low: np.ndarray, high: np.ndarray, hidden: tuple[int, ...]) -> None:
        self.net, self.obs_mean, self.obs_std = net.eval(), obs_mean, obs_std
        self.low, self.high, self.hidden = low, high, hidden

    def act(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        x = torch.as_tensor((obs - self.obs_mean) / self.obs_std, dtype=torch.float32)
        with torch.no_grad():
            out = self.net(x).numpy()
        return np.clip(out, self.low, self.high).astype(np.float32)

    def save(self, folder: Path) -> None:
        save_module(folder, "policy", self.net.state_dict(), {
            "kind": "bc", "hidden": list(self.hidden), "obs_mean": self.obs_mean.tolist(),
            "obs_std": self.obs_std.tolist(), "low": self.low.tolist(), "high": self.high.tolist()})

    @classmethod
    def load(cls, folder: Path) -> BCPolicy:
        state, meta = load_module(folder, "policy", "bc")
        mean, low = np.array(meta["obs_mean"], np.float32), np.array(meta["low"], np.float32)
        net = mlp(len(mean), meta["hidden"], len(low))
        net.load_state_dict(state)
        return cls(net, mean, np.array(meta["obs_std"], np.float32), low,
                   np.array(meta["high"], np.float32), tuple(meta["hidden"]))


class PPOPolicy:
    """A Stable-Baselines3 actor-critic policy with the VecNormalize observation statistics it was
    trained with, saved as ``state_dict`` + JSON (no SB3 zip, no pickle).

    ``deterministic=True`` acts with the Gaussian mean; otherwise it samples with ``rng``.
    """

    def __init__(self, policy: Any, obs_mean: np.ndarray | None, obs_var: np.ndarray | None,
                 clip_obs: float, epsilon: float, net_arch: tuple[int, ...], deterministic: bool) -> None:
        self.policy = policy.eval()
        self.obs_mean, self.obs_var = obs_mean, obs_var
        self.clip_obs, self.epsilon, self.net_arch = clip_obs, epsilon, net_arch
        self.deterministic = deterministic
        space = policy.action_space
        self.low, self.high = space.low.astype(np.float32), space.high.astype(np.float32)

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        if self.obs_mean is None or self.obs_var is None:
            return obs
        return np.clip((obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon), -self.clip_obs,
                       self.clip_obs)

    def act(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        x = torch.as_tensor(self.normalize(obs), dtype=torch.float32)
        with torch.no_grad():
            dist = self.policy.get_distribution(x).distribution
            mean, std = dist.mean.numpy(), dist.stddev.numpy()
        acts = mean if self.deterministic else mean + std * rng.standard_normal(mean.shape)
        return np.clip(acts, self.low, self.high).astype(np.float32)

    def with_mode(self, deterministic: bool) -> PPOPolicy:
        return PPOPolicy(self.policy, self.obs_mean, self.obs_var, self.clip_obs, self.epsilon,
                         self.net_arch, deterministic)

    @staticmethod
    def save_from(folder: Path, model: Any, vecnorm: Any | None, net_arch: tuple[int, ...],
                  extra: dict[str, Any] | None = None) -> None:
        """Save an SB3 ``PPO`` model's policy and its VecNormalize statistics."""
        meta: dict[str, Any] = {
            "kind": "ppo", "net_arch": list(net_arch),
            "obs_dim": int(model.observation_space.shape[0]), "act_dim": int(model.action_space.shape[0]),
            "low": model.action_space.low.tolist(), "high": model.action_space.high.tolist(),
            "obs_mean": None, "obs_var": None, "clip_obs": 10.0, "epsilon": 1e-8, **(extra or {})}
        if vecnorm is not None and vecnorm.norm_obs:
            meta.update(obs_mean=vecnorm.obs_rms.mean.tolist(), obs_var=vecnorm.obs_rms.var.tolist(),
                        clip_obs=float(vecnorm.clip_obs), epsilon=float(vecnorm.epsilon))
        save_module(folder, "policy", model.policy.state_dict(), meta)

    @classmethod
    def load(cls, folder: Path, deterministic: bool = True) -> PPOPolicy:
        from stable_baselines3.common.policies import ActorCriticPolicy

        state, meta = load_module(folder, "policy", "ppo")
        obs_space = spaces.Box(-np.inf, np.inf, shape=(meta["obs_dim"],), dtype=np.float32)
        act_space = spaces.Box(np.array(meta["low"], np.float32), np.array(meta["high"], np.float32))
        arch = list(meta["net_arch"])
        policy = ActorCriticPolicy(obs_space, act_space, lambda _: 0.0,
                                   net_arch={"pi": arch, "vf": arch})
        policy.load_state_dict(state)
        def as_array(v: Any) -> np.ndarray | None:
            return None if v is None else np.array(v, dtype=np.float64)

        return cls(policy, as_array(meta["obs_mean"]), as_array(meta["obs_var"]), meta["clip_obs"],
                   meta["epsilon"], tuple(arch), deterministic)
