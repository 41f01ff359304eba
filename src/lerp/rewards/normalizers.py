"""What PPO optimises: each member's output normalised on its own, averaged, minus the control penalty.

    r_RL(s_{t+1}, a_t) = mean_m N_m(r_m(s_{t+1})) - p * std_m N_m(r_m) - c * sum(a_t^2)

with N_m one of the normalisers below (``--reward-norm``), p the ensemble penalty (0 by default) and c
the task's control penalty (Box actions only). :class:`LearnedReward` computes it for the RL wrapper
and for the reward analysis, so the correlations reported are those of the reward the learner saw.

A new normaliser is a name and its line in :data:`lerp.rewards.reward_norms.REWARD_NORMS` (what config
validation reads) and a function ``(model, clip) -> Normalizer`` under that name in ``_FACTORIES``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from stable_baselines3.common.running_mean_std import RunningMeanStd

from lerp.data.trajectories import Trajectory
from lerp.envs.base import action_features, pays_control_cost
from lerp.errors import LerpError
from lerp.rewards.model import RewardModel, fast_ensemble
from lerp.rewards.reward_norms import REWARD_NORMS


class Normalizer(Protocol):
    def __call__(self, members: np.ndarray, learning: bool) -> np.ndarray:
        """Per-member rewards [M, N] -> normalised [M, N]; ``learning`` is False in analyses (no updates)."""
        ...


def _stats(model: RewardModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    col = lambda t: t.numpy()[:, None].astype(np.float32)  # noqa: E731
    return col(model.out_mean), col(model.out_std), col(model.out_floor)


@dataclass
class Affine:
    """(r - offset) / scale, clipped: ``scale`` (offset 0), ``fixed`` (offset = training mean) and
    ``floor`` (offset = mean on the noisiest rollouts)."""

    offset: np.ndarray | float
    scale: np.ndarray
    clip: float

    def __call__(self, members: np.ndarray, learning: bool) -> np.ndarray:
        return np.clip((members - self.offset) / self.scale, -self.clip, self.clip)


class Running:
    """D-REX's running mean/std of the rewards the learner meets, clipped to +-clip. In analyses (no
    learning) the training data's mean/std stand in for the running statistics."""

    def __init__(self, model: RewardModel, clip: float) -> None:
        self.rms = [RunningMeanStd(shape=()) for _ in range(model.ensemble)]
        self.clip = clip
        self.fixed = Affine(*_stats(model)[:2], clip)

    def __call__(self, members: np.ndarray, learning: bool) -> np.ndarray:
        if not learning:
            return self.fixed(members, False)
        out = np.empty_like(members)
        for m, rms in enumerate(self.rms):
            rms.update(members[m])
            out[m] = np.clip((members[m] - rms.mean) / np.sqrt(rms.var + 1e-8), -self.clip, self.clip)
        return out


def _sigmoid(members: np.ndarray, learning: bool) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-members))


@dataclass
class Squashed:
    """sigmoid((r - training mean) / training std): the sigmoid's bound, over the range of what the member
    learned (raw outputs with a std of about 0.05, as the Atari rewards have, make D-REX's sigmoid 0.5 per step
    give or take 1%: a survival bonus with the learned signal a percent of it)."""

    standardise: Affine

    def __call__(self, members: np.ndarray, learning: bool) -> np.ndarray:
        return _sigmoid(self.standardise(members, learning), learning)


def _identity(members: np.ndarray, learning: bool) -> np.ndarray:
    return members


def _softplus(members: np.ndarray, learning: bool) -> np.ndarray:
    return np.logaddexp(0.0, members)


_FACTORIES: dict[str, Callable[[RewardModel, float], Normalizer]] = {
    "scale": lambda m, c: Affine(0.0, _stats(m)[1], c),
    "fixed": lambda m, c: Affine(*_stats(m)[:2], c),
    "floor": lambda m, c: Affine(_stats(m)[2], _stats(m)[1], c),
    "running": Running,
    "sigmoid": lambda m, c: _sigmoid,
    "sigmoid-fixed": lambda m, c: Squashed(Affine(*_stats(m)[:2], c)),
    "none": lambda m, c: _identity,
    "softplus": lambda m, c: _softplus,
}
NORMALIZERS: dict[str, tuple[str, Callable[[RewardModel, float], Normalizer]]] = {
    name: (summary, _FACTORIES[name]) for name, summary in REWARD_NORMS.items()}
"""Name -> (what it does, :data:`~lerp.rewards.reward_norms.REWARD_NORMS`' line; its factory ``(model, clip)``), in
``REWARD_NORMS``' order (a name without a factory fails here, at import)."""


def get_normalizer(name: str, model: RewardModel, clip: float = 100.0) -> Normalizer:
    if name not in NORMALIZERS:
        raise LerpError(f"unknown reward_norm {name!r}; choose one of {', '.join(NORMALIZERS)}")
    return NORMALIZERS[name][1](model, clip)


class LearnedReward:
    """The reward PPO optimises (module docstring), on batches of (s_{t+1}, a_t)."""

    def __init__(self, model: RewardModel, reward_norm: str = "scale", ctrl_cost: float = 0.0,
                 act_space: Any = None, ensemble_penalty: float = 0.0, clip: float = 100.0) -> None:
        self.model, self.reward_norm, self.ctrl_cost = model, reward_norm, ctrl_cost
        self.act_space, self.ensemble_penalty = act_space, ensemble_penalty
        self.frozen = fast_ensemble(model)
        self.normalizer = get_normalizer(reward_norm, model, clip)
        # the control penalty applies to continuous actions only (decided once: this is the RL hot path)
        self._penalised = ctrl_cost != 0.0 and (act_space is None or pays_control_cost(act_space))

    def __call__(self, next_obs: np.ndarray, actions: np.ndarray, learning: bool = True) -> np.ndarray:
        if self.model.is_image:
            x = np.asarray(next_obs)
        else:
            x = next_obs if next_obs.dtype == np.float32 and next_obs.ndim == 2 else \
                np.asarray(next_obs, dtype=np.float32).reshape(len(next_obs), -1)
        if self.model.use_actions:
            feats = action_features(self.act_space, actions) if self.act_space is not None else actions
            x = np.concatenate([x, np.asarray(feats, np.float32).reshape(len(x), -1)], axis=1)
        members = self.normalizer(self.frozen(x), learning)
        reward = members.mean(0)
        if self.ensemble_penalty and len(members) > 1:
            reward = reward - self.ensemble_penalty * members.std(0)
        if self._penalised:
            acts = actions.reshape(len(actions), -1)
            reward = reward - self.ctrl_cost * np.sum(np.square(acts), axis=1)
        return reward

    def trajectory_return(self, traj: Trajectory) -> float:
        """The return PPO would have assigned to a trajectory (no running-statistics updates)."""
        return float(self(traj.obs[1:], traj.acts, learning=False).sum())
