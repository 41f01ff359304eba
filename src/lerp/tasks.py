"""The task registry: which environments ``lerp`` knows and the per-task settings of each preset.

Returns of MuJoCo v5 tasks are not directly comparable with the paper's v2/v3 numbers (Ant-v5 and
Humanoid-v5 have different observation sizes, 105 and 348); reports say so.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from lerp.errors import LerpError


@dataclass(frozen=True)
class TaskSpec:
    """Per-task facts and preset budgets."""

    name: str
    obs_dim: int
    act_dim: int
    ctrl_cost: float
    """Control penalty c in ``r_learned - c * sum(a^2)`` during RL (D-REX: 0.1 HalfCheetah, 0.001 others)."""
    demonstrator_target: float
    """Ground-truth return at which the demonstrator is frozen (a clearly suboptimal level)."""
    demonstrator_steps: dict[str, int]
    """Most PPO steps on the true reward before the demonstrator is frozen, per preset."""
    rl_steps: dict[str, int]
    """PPO steps on the learned reward, per preset."""
    terminates: bool = True
    """Episodes end when the body falls (all but HalfCheetah). There the progress prior is off by
    default: it always puts the early states on the worse side of a pair, so the learned reward pays less
    than nothing near the start state and the learner's best move is to fall; and pairs need noise levels
    at least 0.3 apart (D-REX's rule): among near-random rollouts the less noisy one often falls first,
    so close pairs teach that flailing is worse than falling (results/levers.md)."""


MUJOCO_TASKS: dict[str, TaskSpec] = {
    t.name: t
    for t in [
        TaskSpec("HalfCheetah-v5", 17, 6, 0.1, 500, {"smoke": 2048, "quick": 400_000, "paper": 400_000},
                 {"smoke": 2048, "quick": 600_000, "paper": 10_000_000}, terminates=False),
        TaskSpec("Hopper-v5", 11, 3, 0.001, 700, {"smoke": 2048, "quick": 400_000, "paper": 400_000},
                 {"smoke": 2048, "quick": 600_000, "paper": 10_000_000}),
        TaskSpec("Walker2d-v5", 17, 6, 0.001, 600, {"smoke": 2048, "quick": 500_000, "paper": 500_000},
                 {"smoke": 2048, "quick": 600_000, "paper": 10_000_000}),
        TaskSpec("Ant-v5", 105, 8, 0.001, 600, {"smoke": 2048, "quick": 1_000_000, "paper": 1_000_000},
                 {"smoke": 2048, "quick": 600_000, "paper": 10_000_000}),
        TaskSpec("Humanoid-v5", 348, 17, 0.001, 400, {"smoke": 2048, "quick": 1_000_000, "paper": 1_000_000},
                 {"smoke": 2048, "quick": 600_000, "paper": 10_000_000}),
    ]
}

ATARI_TASKS = [
    "ALE/Enduro-v5", "ALE/KungFuMaster-v5", "ALE/Pong-v5", "ALE/Qbert-v5",
    "ALE/Seaquest-v5", "ALE/SpaceInvaders-v5", "ALE/MsPacman-v5",
]


def get_task(name: str) -> TaskSpec:
    """Return the spec of a known task, or raise a :class:`LerpError` listing the known ones."""
    if name in MUJOCO_TASKS:
        return MUJOCO_TASKS[name]
    if name in ATARI_TASKS:
        raise LerpError(f"task {name!r} is an Atari game; the Atari pipeline is not implemented yet "
                        f"(MuJoCo tasks: {', '.join(MUJOCO_TASKS)})")
    raise LerpError(f"unknown task {name!r}; known tasks: {', '.join(MUJOCO_TASKS)}")


class ProgressInfo(gym.Wrapper):
    """Adds ``info["x_progress"]``: the torso's x displacement since the last reset."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._x0 = 0.0

    def _x(self) -> float:
        return float(self.env.unwrapped.data.qpos[0])  # type: ignore[attr-defined]

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._x0 = self._x()
        return obs, info

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, rew, term, trunc, info = self.env.step(action)
        info["x_progress"] = self._x() - self._x0
        return obs, rew, term, trunc, info


def _quiet_mujoco() -> None:
    """Drop MuJoCo's deprecation notice about 'settotalmass' in the stock XML files (printed for every
    environment made); other MuJoCo warnings still reach stderr."""
    import sys

    import mujoco

    def warn(msg: str) -> None:
        if "settotalmass" not in msg:
            print(f"MuJoCo warning: {msg}", file=sys.stderr)

    mujoco.set_mju_user_warning(warn)


_quiet_mujoco()


def make_env(name: str, seed: int | None = None) -> gym.Env:
    """Create a task environment (with :class:`ProgressInfo`); ``seed`` seeds its action space."""
    get_task(name)
    os.environ.setdefault("MUJOCO_GL", "egl")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = ProgressInfo(gym.make(name))
    if seed is not None:
        env.action_space.seed(seed)
    return env


def action_bounds(name: str) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper action bounds of a task."""
    env = make_env(name)
    space = env.action_space
    env.close()
    assert isinstance(space, gym.spaces.Box)
    return space.low.astype(np.float32), space.high.astype(np.float32)
