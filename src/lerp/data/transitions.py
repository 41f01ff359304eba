"""Raw transitions (s_t, a_t, s_{t+1}, done) in flat arrays: what the adversarial methods' discriminators and
GIRIL's model train on, from trajectories or from the learner's recorded steps. Vector states are float32
[N, D]; image stacks stay uint8 [N, C, H, W] (the networks scale them)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from lerp.data.trajectories import Trajectory
from lerp.envs.base import action_features


def states(a: np.ndarray) -> np.ndarray:
    """States as the networks take them: image stacks unchanged (uint8), anything else flat float32."""
    a = np.asarray(a)
    if a.ndim == 4 and a.dtype == np.uint8:
        return a
    return a.reshape(len(a), -1).astype(np.float32, copy=False)


@dataclass
class Transitions:
    """Raw transitions: s_t [N, D], a_t [N, A] (action features), s_{t+1} [N, D], done [N] (a real
    termination, not the time limit)."""

    obs: np.ndarray
    acts: np.ndarray
    next_obs: np.ndarray
    dones: np.ndarray

    def __len__(self) -> int:
        return len(self.obs)

    def take(self, rows: np.ndarray) -> Transitions:
        return Transitions(self.obs[rows], self.acts[rows], self.next_obs[rows], self.dones[rows])

    @staticmethod
    def of(trajs: Sequence[Trajectory], act_space: Any) -> Transitions:
        """All transitions of the trajectories; the last one of a terminated episode is done."""
        obs, acts, nxt, dones = [], [], [], []
        for t in trajs:
            n = len(t)
            obs.append(states(t.obs[:-1]))
            nxt.append(states(t.obs[1:]))
            acts.append(action_features(act_space, t.acts))
            d = np.zeros(n, dtype=bool)
            d[-1] = bool(t.terminated)
            dones.append(d)
        return Transitions(np.concatenate(obs), np.concatenate(acts).astype(np.float32), np.concatenate(nxt),
                           np.concatenate(dones))

    @staticmethod
    def concat(parts: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]], act_space: Any
               ) -> Transitions:
        """From :class:`RewardVecEnv`'s recorded steps (each [n_envs, ...])."""
        obs, acts, nxt, dones = (np.concatenate([p[i] for p in parts]) for i in range(4))
        return Transitions(states(obs), action_features(act_space, acts).astype(np.float32), states(nxt),
                           dones.astype(bool))
