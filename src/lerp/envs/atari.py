"""The Atari family: the seven games of the paper's Table 1 through ale-py (ROMs bundled, nothing downloaded).

Semantics, the same for every method: ``ALE/<Game>-v5`` with ``frameskip=1`` and **no sticky actions**
(``repeat_action_probability=0``, as the NoFrameskip-v4 games the D-REX reference and the paper used), the
minimal action set, then gymnasium's ``AtariPreprocessing``: up to 30 no-op starts, frame skip 4 with a max
over the last two frames, 84x84 grayscale; then a stack of the last 4 frames (observations uint8
[4, 84, 84]). The full game is played: a lost life does not end the episode. ``info["progress"]`` is the
game score of the episode so far (the unclipped sum of rewards), which is also the return.

``MASKS`` are the rows of the 84x84 frame that show the score, lives and timers, zeroed in every frame
the reward network sees (:func:`mask_frames`) so that it cannot read the score off the screen. Published
rows (the D-REX reference) for Space Invaders, Pong, Enduro, Q*bert, Seaquest and Ms Pac-Man; Kung Fu Master's
(the top 23 rows: score, timer, lives and both energy bars) read off its frames here. They are checked on
real frames by the tests: the same emulator state with only the score's RAM bytes changed renders
differently only inside the masked rows.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from lerp.envs.base import TaskFamily, TaskSpec
from lerp.errors import LerpError

GAMES = ("Enduro", "KungFuMaster", "Pong", "Qbert", "Seaquest", "SpaceInvaders", "MsPacman")

MASKS: dict[str, tuple[tuple[int, int], ...]] = {
    "SpaceInvaders": ((0, 10),),
    "Pong": ((0, 10),),
    "Enduro": ((70, 84),),
    "Qbert": ((0, 12),),
    "Seaquest": ((0, 12), (68, 84)),
    "MsPacman": ((69, 84),),
    "KungFuMaster": ((0, 23),),
}
"""Per game, [start, stop) row ranges of the 84x84 frame to zero (score, lives, timers)."""


def game_of(task: str) -> str:
    """``ALE/Pong-v5`` -> ``Pong``."""
    return task.removeprefix("ALE/").split("-")[0]


def mask_frames(obs: np.ndarray, game: str) -> np.ndarray:
    """A copy of frame stacks [..., 84, 84] with the game's score rows zeroed."""
    out = np.array(obs, copy=True)
    for start, stop in MASKS[game]:
        out[..., start:stop, :] = 0
    return out


class ScoreProgress(gym.Wrapper):
    """Adds ``info["progress"]``: the game score of the episode so far."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._score = 0.0

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self._score = 0.0
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, rew, term, trunc, info = self.env.step(action)
        self._score += float(rew)
        info["progress"] = self._score
        return obs, rew, term, trunc, info


def raw_env(game: str) -> gym.Env:
    """The game before preprocessing (frameskip 1, no sticky actions, minimal action set)."""
    try:
        import ale_py
    except ImportError:
        raise LerpError("Atari games need ale-py: pip install 'lerp[atari]'") from None
    gym.register_envs(ale_py)
    return gym.make(f"ALE/{game}-v5", frameskip=1, repeat_action_probability=0.0, full_action_space=False)


def make(spec: TaskSpec) -> gym.Env:
    try:
        import cv2  # noqa: F401 - AtariPreprocessing resizes with OpenCV
    except ImportError:
        raise LerpError("Atari preprocessing needs OpenCV: pip install 'lerp[atari]'") from None
    from gymnasium.wrappers import AtariPreprocessing, FrameStackObservation

    env = AtariPreprocessing(raw_env(game_of(spec.name)), noop_max=30, frame_skip=4, screen_size=84,
                             terminal_on_life_loss=False, grayscale_obs=True, scale_obs=False)
    return ScoreProgress(FrameStackObservation(env, 4))


def _spec(game: str) -> TaskSpec:
    return TaskSpec(f"ALE/{game}-v5", "atari", ctrl_cost=0.0, demonstrator_target=None,
                    demonstrator_steps={"smoke": 2048, "quick": 1_000_000, "paper": 10_000_000},
                    rl_steps={"smoke": 2048, "quick": 1_000_000, "paper": 12_500_000}, terminates=True,
                    max_steps=27_000,
                    note="Atari: the pipeline's CNN networks are not implemented yet; this family provides the "
                         "games, their preprocessing and their score masks.")


FAMILY = TaskFamily(name="atari", tasks={s.name: s for s in map(_spec, GAMES)}, make=make,
                    progress_label="game score")
