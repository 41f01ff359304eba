"""Environments of one task stepped together: what :func:`lerp.data.rollouts.collect` and the PPO of
:mod:`lerp.algorithms.ppo` step, one call per time step for all of them.

:class:`EnvBatch` holds ``n`` task environments (:func:`lerp.envs.make_env`). Every reset goes through the
environment itself (gymnasium's own ``reset(seed=...)``, so the initial states are gymnasium's), and
:meth:`EnvBatch.step` steps the given slots. The generic batch calls each environment's ``step``; a task
family may register a *lean* step for its tasks (:attr:`lerp.envs.base.TaskFamily.lean`) that computes
the same observations, rewards, terminations and progress straight from the simulator for all slots at
once, without gymnasium's per-step Python (MuJoCo: :data:`lerp.envs.mujoco.LEAN`). A lean step must
give the environment's numbers bit for bit (``tests/test_env_batch.py`` checks every registered one).

:class:`lerp.envs.vecenv.BatchVecEnv` is SB3's ``DummyVecEnv`` stepping such a batch (the same seeding, resets
and ``terminal_observation`` / ``TimeLimit.truncated`` entries, and ``info["progress"]``); it lives apart, so that
the task registry, which reads this module, imports no SB3 or torch.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

StepResult = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""observations [k, ...], rewards [k], terminated [k], truncated [k], progress [k] of the slots stepped."""


@dataclass(frozen=True)
class Lean:
    """A family's own step of one task's environments, all given slots at once (see the module docstring)."""

    step: Callable[[Sequence[Any], np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]
    """``(raw envs, actions) -> (observations, rewards, terminated, positions)`` for one step of the given
    unwrapped environments; the time limit is :class:`EnvBatch`'s, ``positions`` the progress measure's
    reading after the step."""
    position: Callable[[Any], float]
    """The progress measure's reading of one unwrapped environment (after a reset: the origin)."""
    fits: Callable[[Any], bool] = lambda raw: True
    """Whether an unwrapped environment is the one this step was written for (the attributes it reads and the
    options it assumes); where it is not (another gymnasium version, other options), the environment's own
    step is used."""


class EnvBatch:
    """``n`` environments of one task; slot ``k`` is reset on its own and stepped with the others.

    With ``lean`` (a family's :class:`Lean` step for this task) the environments' own ``step`` is bypassed:
    the batch then keeps the time limit (the registered ``max_episode_steps``, as gymnasium's ``TimeLimit``)
    and the progress (the lean position's change since the reset) itself."""

    def __init__(self, envs: Sequence[gym.Env], lean: Lean | None = None) -> None:
        self.envs = list(envs)
        self.num = len(self.envs)
        self.lean = lean
        self._raw = [env.unwrapped for env in self.envs]
        spec = self.envs[0].spec if self.envs else None
        self.max_episode_steps = spec.max_episode_steps if spec is not None else None
        self._elapsed = np.zeros(self.num, dtype=np.int64)
        self._x0 = np.zeros(self.num)

    def reset(self, k: int, seed: int | None = None) -> np.ndarray:
        """A new episode in slot ``k`` (gymnasium's reset; ``seed`` reseeds the slot's generator); its first
        observation."""
        obs, _ = self.envs[k].reset(seed=seed)
        self._elapsed[k] = 0
        if self.lean is not None:
            self._x0[k] = self.lean.position(self._raw[k])
        return np.asarray(obs)

    def step(self, slots: Sequence[int] | np.ndarray, actions: np.ndarray) -> StepResult:
        """One step of the given slots with ``actions`` [len(slots), ...]."""
        slots = np.asarray(slots, dtype=np.int64)
        if self.lean is None:
            rows = [self.envs[k].step(a.item() if a.ndim == 0 else a) for k, a in zip(slots, actions, strict=True)]
            return (np.stack([np.asarray(r[0]) for r in rows]), np.asarray([float(r[1]) for r in rows]),
                    np.asarray([bool(r[2]) for r in rows]), np.asarray([bool(r[3]) for r in rows]),
                    np.asarray([float(r[4].get("progress", np.nan)) for r in rows]))
        obs, rews, term, x = self.lean.step([self._raw[k] for k in slots], np.asarray(actions))
        self._elapsed[slots] += 1
        trunc = (self._elapsed[slots] >= self.max_episode_steps if self.max_episode_steps is not None
                 else np.zeros(len(slots), dtype=bool))
        return obs, rews, term, trunc, x - self._x0[slots]


__all__ = ["EnvBatch", "Lean", "StepResult"]
