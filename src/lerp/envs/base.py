"""What every task family provides, and the action-space helpers that make the pipeline space-agnostic.

A *task family* (MuJoCo, classic control, Atari, ...) is one module that registers a :class:`TaskFamily`:
how to make its environments (with ``info["progress"]``, the family's progress measure), what its progress
measure is called, and the per-task facts and budgets in :class:`TaskSpec`. Everything that depends on
the action space (uniform noise, the random policy, BC's loss, the control cost) is decided here from the
gymnasium space, so a new family adds no branches elsewhere.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from lerp.envs.batch import Lean
from lerp.errors import LerpError


class Games(Protocol):
    """``num`` environments stepped together, each reset on its own (:attr:`TaskFamily.make_games`)."""

    num: int

    def start(self, seed: int) -> np.ndarray:
        """A new episode in every slot, slot k seeded with ``seed + k``; their first observations."""
        ...

    def reset(self, k: int) -> np.ndarray:
        """The next episode in slot ``k``, drawn from the slot's own generator; its first observation."""
        ...

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Step every slot: observations, rewards, terminated, truncated, progress (``info["progress"]``)."""
        ...


@dataclass(frozen=True)
class TaskSpec:
    """Per-task facts and preset budgets."""

    name: str
    family: str
    ctrl_cost: float
    """Control penalty c in ``r_learned - c * sum(a^2)`` during RL (D-REX: 0.1 HalfCheetah, 0.001 others);
    only continuous (Box) actions pay it."""
    demonstrator_target: float | None
    """Ground-truth return at which the demonstrator is frozen (a clearly suboptimal level)."""
    demonstrator_steps: dict[str, int]
    """Most PPO steps on the true reward before the demonstrator is frozen, per preset."""
    rl_steps: dict[str, int]
    """PPO steps on the learned reward, per preset."""
    terminates: bool = True
    """Episodes end when the agent fails (a fall), not only at the time limit. There the progress prior is
    off by default and pairs need noise levels at least 0.3 apart (see the README's Decisions)."""
    max_steps: int = 1000
    """Episode length cap of demonstrations, rollouts and evaluation."""
    learner_init: str = "scratch"
    """Where the learner's PPO starts at the quick preset (``rl.learner_init``): ``scratch`` or ``bc`` (the
    actor regressed on BC, for continuous actions on vector observations). The paper preset always starts
    from scratch, as the paper does, and so does the smoke preset (a check that every stage runs)."""
    preset_overrides: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)
    """Further ``{preset: {section: {field: value}}}`` the family sets for this task."""
    note: str = ""
    """A sentence every report of this task carries (e.g. why returns differ from the paper's)."""
    frame_mask: tuple[tuple[int, int], ...] = ()
    """Image observations: [start, stop) rows of each frame zeroed in what the reward network sees (the
    score and lives of an Atari game), so that it cannot learn to read the true return off the screen."""


@dataclass(frozen=True)
class TaskFamily:
    """A family of tasks: its specs, how to make an environment, and its progress measure."""

    name: str
    tasks: dict[str, TaskSpec]
    make: Callable[[TaskSpec], gym.Env]
    """Build one environment that writes ``info["progress"]`` at every step."""
    progress_label: str
    """What ``progress`` measures, for tables and plots (e.g. "forward progress (m)")."""
    survival_counts_as_progress: bool = False
    """True where staying alive is the task (CartPole): then a long episode is never flagged as
    'beating the demonstrations only by surviving'."""
    make_games: Callable[[TaskSpec, int], Games] | None = None
    """Where the family has one: ``n`` episodes' environments stepped together in C++ (ale-py's vector
    environment), which :func:`lerp.data.rollouts.collect` then uses instead of ``n`` Python environments."""
    image_observations: bool = False
    """Observations are image stacks (methods that need vectors refuse these tasks up front)."""
    progress_is_return: bool = False
    """True where the progress measure is the return itself (the Atari score): a higher return is never
    'only by surviving' there."""
    episodic_life: Callable[[gym.Env], gym.Env] | None = None
    """Where the family's games have lives: a wrapper ending an episode at a lost life, the game going on at the
    next ``reset`` (``demonstrator.episodic_life``)."""
    lean: Mapping[str, Lean] = field(default_factory=dict)
    """Per task, where the family has one: its step computed for a whole :class:`~lerp.envs.batch.EnvBatch`
    at once, bit for bit the environment's own (:mod:`lerp.envs.batch`)."""


# ---- action spaces ---------------------------------------------------------------------------------

def is_discrete(space: gym.Space[Any]) -> bool:
    return isinstance(space, spaces.Discrete)


def check_supported(space: gym.Space[Any], what: str) -> None:
    if not isinstance(space, spaces.Box | spaces.Discrete):
        raise LerpError(f"{what} space {space} is not supported (Box or Discrete)")


def uniform_actions(space: gym.Space[Any], n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` actions drawn uniformly from the space: U in eq. (10) and the random policy."""
    if isinstance(space, spaces.Discrete):
        return (space.start + rng.integers(int(space.n), size=n)).astype(np.int64)
    assert isinstance(space, spaces.Box)
    low, high = space.low.astype(np.float32), space.high.astype(np.float32)
    return rng.uniform(low, high, size=(n, *space.shape)).astype(np.float32)


def pays_control_cost(space: gym.Space[Any]) -> bool:
    """Whether the RL-time control penalty c * sum(a^2) applies: continuous (Box) actions only."""
    return not isinstance(space, spaces.Discrete)


def action_features(space: gym.Space[Any], actions: np.ndarray) -> np.ndarray:
    """Actions as float features [N, A] for networks: Box as is, Discrete one-hot."""
    if isinstance(space, spaces.Discrete):
        return np.eye(int(space.n), dtype=np.float32)[np.asarray(actions, np.int64) - space.start]
    return np.asarray(actions, np.float32).reshape(len(actions), -1)


def action_dim(space: gym.Space[Any]) -> int:
    """Width of :func:`action_features`."""
    if isinstance(space, spaces.Discrete):
        return int(space.n)
    return int(np.prod(space.shape or ()))


def space_to_json(space: gym.Space[Any]) -> dict[str, Any]:
    """A JSON description of a Box or Discrete space (for saved policies)."""
    if isinstance(space, spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n), "start": int(space.start)}
    if isinstance(space, spaces.Box):
        return {"type": "Box", "shape": list(space.shape), "dtype": str(space.dtype),
                "low": _finite(space.low),
                "high": _finite(space.high)}
    raise LerpError(f"space {space} is not supported (Box or Discrete)")


def _finite(a: np.ndarray) -> list[Any] | float | None:
    """A bound as JSON: one number where every entry is the same (an image's 0 and 255), else a list; null for
    an infinite entry."""
    values = [None if not np.isfinite(v) else float(v) for v in np.asarray(a, np.float64).ravel()]
    return values[0] if values and all(v == values[0] for v in values) else values


def space_from_json(d: dict[str, Any]) -> gym.Space[Any]:
    if d["type"] == "Discrete":
        return spaces.Discrete(d["n"], start=d.get("start", 0))
    shape = tuple(d["shape"])

    dtype = np.dtype(d["dtype"])

    def arr(v: list[Any] | float | None, inf: float) -> np.ndarray:
        if not isinstance(v, list):  # one number for every entry
            return np.full(shape, inf if v is None else v, dtype=np.float64).astype(dtype)
        return np.array([inf if x is None else x for x in v], dtype=np.float64).reshape(shape).astype(dtype)

    return spaces.Box(arr(d["low"], -np.inf), arr(d["high"], np.inf), shape=shape, dtype=dtype)
