"""The learner's environment: the true reward swapped for the learned one before PPO sees anything.

:class:`RewardVecEnv` sits between the task environments and VecNormalize. With a reward model it
replaces the environment's reward by :class:`~lerp.rewards.normalizers.LearnedReward` of the state each
action led to (at an episode's end the true last state, not the reset one), so PPO never sees the
ground truth; the true reward, episode length and progress are written into ``info`` beside the learned
return, for monitoring only. With ``sign`` (and no model or ``reward_fn``) PPO sees the sign of each
true reward instead (-1, 0 or 1: baselines' ``ClipRewardEnv``), the true reward still in ``info``.

Instead of a model, ``reward_fn(obs, acts, next_obs, dones)`` may compute the rewards of a step from the
raw transition (the adversarial methods' discriminator, which changes as it trains); with ``record`` the
raw transitions are kept in ``recorded`` for whoever trains on them.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from lerp.rewards.model import RewardModel
from lerp.rewards.normalizers import LearnedReward


def _states(obs: Any, copy: bool = True) -> np.ndarray:
    """Observations as the reward networks take them: float32 vectors, or uint8 image stacks as they are
    (a quarter of the memory of float32 for recorded transitions)."""
    a = np.asarray(obs)
    dtype = np.uint8 if a.dtype == np.uint8 and a.ndim == 4 else np.float32
    return np.array(a, dtype=dtype) if copy else np.asarray(a, dtype=dtype)


class RewardVecEnv(VecEnvWrapper):
    """Swap the true reward for a learned one (or keep it, with ``model=None``) and log both."""

    def __init__(self, venv: VecEnv, model: RewardModel | None = None, reward_norm: str = "scale",
                 ctrl_cost: float = 0.0, ensemble_penalty: float = 0.0, clip: float = 100.0,
                 reward_fn: Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray] | None = None,
                 record: bool = False, sign: bool = False) -> None:
        super().__init__(venv)
        if sign and (model is not None or reward_fn is not None):
            raise ValueError("sign clips the true reward; a learned reward has its own scale")
        self.sign = sign
        self.model = model
        self.reward_fn = reward_fn
        self.record = record
        self.recorded: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        self._obs: np.ndarray | None = None
        n = venv.num_envs
        self._true = np.zeros(n)
        self._learned = np.zeros(n)
        self._len = np.zeros(n, dtype=np.int64)
        self._actions = np.zeros((n,) + venv.action_space.shape)  # type: ignore[operator]
        self.reward = (LearnedReward(model, reward_norm, ctrl_cost, venv.action_space, ensemble_penalty, clip)
                       if model is not None else None)

    def reset(self) -> Any:
        self._true[:] = 0
        self._learned[:] = 0
        self._len[:] = 0
        obs = self.venv.reset()
        if self.reward_fn is not None or self.record:  # the transitions' s_t
            self._obs = _states(obs)
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)
        self.venv.step_async(actions)

    def step_wait(self) -> Any:
        obs, true_rews, dones, infos = self.venv.step_wait()
        seen = np.sign(true_rews).astype(np.float32) if self.sign else true_rews  # PPO's reward without a model
        if self.reward is None and self.reward_fn is None and not self.record:
            rews = seen
        else:
            next_obs = _states(obs, copy=False)
            if dones.any():  # the reward is for s_{t+1}: the true last state, not the reset one
                next_obs = next_obs.copy()
                for k in np.flatnonzero(dones):
                    next_obs[k] = infos[k]["terminal_observation"]
            # an episode cut by the time limit is not absorbing: only a real termination counts as done
            ended = np.array([bool(d) and not infos[k].get("TimeLimit.truncated", False)
                              for k, d in enumerate(dones)])
            if self.reward_fn is not None:
                assert self._obs is not None, "reset() first"
                rews = np.asarray(self.reward_fn(self._obs, self._actions, next_obs, ended), dtype=np.float32)
            elif self.reward is not None:
                rews = self.reward(next_obs, self._actions).astype(np.float32)
            else:
                rews = seen
            if self.record:
                assert self._obs is not None, "reset() first"
                self.recorded.append((self._obs, np.array(self._actions, dtype=np.float32), next_obs, ended))
            self._obs = _states(obs)
        self._true += true_rews
        self._learned += rews
        self._len += 1
        for i, done in enumerate(dones):
            infos[i]["true_reward"] = float(true_rews[i])
            if done:
                infos[i]["episode"] = {"r": float(self._learned[i]), "l": int(self._len[i]),
                                       "true_r": float(self._true[i]),
                                       "progress": float(infos[i].get("progress", np.nan)),
                                       "t": time.time()}
                self._true[i] = self._learned[i] = self._len[i] = 0
        return obs, rews, dones, infos


