"""Classic control with discrete actions: CartPole-v1, the smallest task with a ``Discrete`` action space.

It exercises every action-space-dependent part of the pipeline (uniform noise over actions, the random
policy, BC as a classifier, PPO's categorical policy, no control cost) in seconds. Progress is the number
of steps the pole stayed up, which for CartPole is the task itself.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from lerp.envs.base import TaskFamily, TaskSpec


class StepsUp(gym.Wrapper):
    """Adds ``info["progress"]``: steps since the reset with the pole up."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._t = 0

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self._t = 0
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, rew, term, trunc, info = self.env.step(action)
        self._t += 0 if term else 1
        info["progress"] = float(self._t)
        return obs, rew, term, trunc, info


def make(spec: TaskSpec) -> gym.Env:
    return StepsUp(gym.make(spec.name))


FAMILY = TaskFamily(
    name="classic",
    tasks={"CartPole-v1": TaskSpec(
        "CartPole-v1", "classic", ctrl_cost=0.0, demonstrator_target=150.0,
        demonstrator_steps={"smoke": 2048, "quick": 100_000, "paper": 100_000},
        rl_steps={"smoke": 2048, "quick": 100_000, "paper": 500_000}, terminates=True, max_steps=500)},
    make=make,
    progress_label="steps balanced",
    survival_counts_as_progress=True,
)
