"""The MuJoCo family: the paper's five locomotion tasks in gymnasium's v5 versions.

Progress is the torso's x displacement since the reset (``qpos[0]``), so a policy that stands still until
the time limit shows as a long episode with about 0 m. Returns of MuJoCo v5 tasks are not directly
comparable with the paper's v2/v3 numbers (Ant-v5 and Humanoid-v5 have other observation sizes, 105 and
348); reports say so.
"""

from __future__ import annotations

import sys
from typing import Any

import gymnasium as gym

from lerp.envs.base import TaskFamily, TaskSpec


class ProgressInfo(gym.Wrapper):
    """Adds ``info["progress"]``: the torso's x displacement since the last reset."""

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
        info["progress"] = self._x() - self._x0
        return obs, rew, term, trunc, info


_QUIET = False


def _quiet_mujoco() -> None:
    """Route MuJoCo's warnings to stderr (its default handler also appends them to ``MUJOCO_LOG.TXT`` in
    the working folder) and drop the deprecation notice about 'settotalmass' in the stock XML files."""
    global _QUIET
    if _QUIET:
        return
    import mujoco

    def warn(msg: str) -> None:
        if "settotalmass" not in msg:
            print(f"MuJoCo warning: {msg}", file=sys.stderr)

    mujoco.set_mju_user_warning(warn)
    _QUIET = True


def make(spec: TaskSpec) -> gym.Env:
    _quiet_mujoco()
    return ProgressInfo(gym.make(spec.name))


V5_NOTE = ("MuJoCo v5 observations differ from the paper's v2/v3 for this task; returns are not directly "
           "comparable with the paper's.")


def _spec(name: str, ctrl: float, target: float, demo_steps: int, terminates: bool = True, note: str = "") -> TaskSpec:
    return TaskSpec(name, "mujoco", ctrl, target, {"smoke": 2048, "quick": demo_steps, "paper": demo_steps},
                    {"smoke": 2048, "quick": 600_000, "paper": 10_000_000}, terminates=terminates, note=note)


FAMILY = TaskFamily(
    name="mujoco",
    tasks={s.name: s for s in [
        _spec("HalfCheetah-v5", 0.1, 500, 400_000, terminates=False),
        _spec("Hopper-v5", 0.001, 700, 400_000),
        _spec("Walker2d-v5", 0.001, 600, 500_000),
        _spec("Ant-v5", 0.001, 1200, 1_000_000, note=V5_NOTE),
        _spec("Humanoid-v5", 0.001, 400, 1_000_000, note=V5_NOTE),
    ]},
    make=make,
    progress_label="forward progress (m)",
)
