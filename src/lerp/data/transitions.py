"""Raw transitions (s_t, a_t, s_{t+1}, done): what the adversarial methods' discriminators and GIRIL's model
train on, from trajectories or from the learner's recorded steps. Vector states are float32 [N, D]; image
stacks stay uint8 [N, C, H, W] (the networks scale them).

Two layouts, one interface (``len``, ``acts``, ``dones``, ``obs``, ``next_obs`` and ``take(rows)``, which
gives a :class:`Transitions` batch):

* :class:`Transitions`: s_t and s_{t+1} as two arrays [N, ...]. A batch, or the learner's recorded steps
  (:meth:`Transitions.concat`).
* :class:`IndexedTransitions`: every state of the trajectories once, in one array [sum(T_i + 1), ...], and
  each transition's s_t and s_{t+1} as rows of it; s_{t+1} is looked up when a batch is drawn. What
  :meth:`Transitions.of` builds from trajectories: half the memory of two arrays (20 full-game Atari
  demonstrations of 4 x 84 x 84 stacks hold about 1.7 GB of states instead of 3.4 GB).
"""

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

    @property
    def nbytes(self) -> int:
        """Bytes of the arrays held."""
        return sum(int(a.nbytes) for a in (self.obs, self.acts, self.next_obs, self.dones))

    @staticmethod
    def of(trajs: Sequence[Trajectory], act_space: Any) -> IndexedTransitions:
        """All transitions of the trajectories, each state stored once (:class:`IndexedTransitions`); the last
        one of a terminated episode is done."""
        return IndexedTransitions.of(trajs, act_space)

    @staticmethod
    def concat(parts: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]], act_space: Any
               ) -> Transitions:
        """From :class:`RewardVecEnv`'s recorded steps (each [n_envs, ...])."""
        obs, acts, nxt, dones = (np.concatenate([p[i] for p in parts]) for i in range(4))
        return Transitions(states(obs), action_features(act_space, acts).astype(np.float32), states(nxt),
                           dones.astype(bool))


@dataclass
class IndexedTransitions:
    """Transitions whose states are rows of one array: ``states`` [M, ...] holds each state once,
    transition i is (``states[index[i]]``, ``acts[i]``, ``states[next_index[i]]``, ``dones[i]``); ``acts``
    [N, A] (action features), ``dones`` [N] as in :class:`Transitions`. :meth:`take` gives exactly the
    batch that the two-array layout of the same transitions gives."""

    states: np.ndarray
    acts: np.ndarray
    dones: np.ndarray
    index: np.ndarray
    next_index: np.ndarray

    def __len__(self) -> int:
        return len(self.index)

    @property
    def obs(self) -> np.ndarray:
        """s_t of every transition [N, ...] (a copy: for small sets, or for statistics of vector states)."""
        return self.states[self.index]

    @property
    def next_obs(self) -> np.ndarray:
        """s_{t+1} of every transition [N, ...] (a copy)."""
        return self.states[self.next_index]

    @property
    def nbytes(self) -> int:
        """Bytes of the arrays held."""
        return sum(int(a.nbytes) for a in (self.states, self.acts, self.dones, self.index, self.next_index))

    def take(self, rows: np.ndarray) -> Transitions:
        """The batch of transitions ``rows``, s_t and s_{t+1} looked up in ``states``."""
        return Transitions(self.states[self.index[rows]], self.acts[rows], self.states[self.next_index[rows]],
                           self.dones[rows])

    @staticmethod
    def of(trajs: Sequence[Trajectory], act_space: Any) -> IndexedTransitions:
        """All transitions of the trajectories, their T_e + 1 states laid end to end, trajectory after
        trajectory; the last transition of a terminated episode is done."""
        obs, acts, dones, index = [], [], [], []
        start = 0
        for t in trajs:
            n = len(t)
            obs.append(states(t.obs))
            acts.append(action_features(act_space, t.acts))
            d = np.zeros(n, dtype=bool)
            d[-1] = bool(t.terminated)
            dones.append(d)
            index.append(start + np.arange(n, dtype=np.int64))
            start += n + 1
        first = np.concatenate(index)
        return IndexedTransitions(np.concatenate(obs), np.concatenate(acts).astype(np.float32), np.concatenate(dones),
                                  first, first + 1)
