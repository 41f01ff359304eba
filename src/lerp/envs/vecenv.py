"""SB3's ``DummyVecEnv`` over an :class:`~lerp.envs.batch.EnvBatch` (apart from :mod:`lerp.envs.batch`, whose
batch and lean steps the task registry reads without importing SB3 or torch)."""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv

from lerp.envs.batch import EnvBatch


class BatchVecEnv(DummyVecEnv):
    """SB3's DummyVecEnv over an :class:`EnvBatch`: all environments stepped in one call.

    Resets, seeds (``seed(s)`` gives environment i the seed ``s + i`` at the next reset) and the info
    entries PPO and :class:`~lerp.rewards.vecenv.RewardVecEnv` read (``terminal_observation``,
    ``TimeLimit.truncated``, ``progress``) are DummyVecEnv's; an environment's own info keys (the reward
    terms) are not passed on."""

    def __init__(self, batch: EnvBatch) -> None:
        self.batch = batch
        super().__init__([lambda env=env: env for env in batch.envs])  # type: ignore[misc]
        self._all = np.arange(self.num_envs)

    def reset(self) -> Any:
        for i in range(self.num_envs):
            self._save_obs(i, self.batch.reset(i, seed=self._seeds[i]))
            self.reset_infos[i] = {}
        self._reset_seeds()
        self._reset_options()
        return self._obs_from_buf()

    def step_wait(self) -> Any:
        obs, rews, term, trunc, prog = self.batch.step(self._all, self.actions)
        infos: list[dict[str, Any]] = []
        for i in range(self.num_envs):
            done = bool(term[i] or trunc[i])
            info: dict[str, Any] = {"progress": float(prog[i]), "TimeLimit.truncated": bool(trunc[i] and not term[i])}
            self.buf_dones[i] = done
            if done:
                info["terminal_observation"] = obs[i]
                self._save_obs(i, self.batch.reset(i))
            else:
                self._save_obs(i, obs[i])
            infos.append(info)
        self.buf_rews[:] = rews
        return self._obs_from_buf(), np.copy(self.buf_rews), np.copy(self.buf_dones), infos  # fresh dicts
