"""The registry of task families and tasks.

A family is one module (``mujoco.py``, ``classic.py``, ``atari.py``) that builds a
:class:`~lerp.envs.base.TaskFamily` and is listed in ``_FAMILY_MODULES``. Everything else asks this module
for a task's spec, environments and spaces.
"""

from __future__ import annotations

import functools
import importlib
import os
import warnings
from typing import Any

import gymnasium as gym

from lerp.envs.base import TaskFamily, TaskSpec, check_supported
from lerp.envs.batch import EnvBatch
from lerp.errors import LerpError

_FAMILY_MODULES = ("lerp.envs.mujoco", "lerp.envs.classic", "lerp.envs.atari")


@functools.cache
def families() -> dict[str, TaskFamily]:
    """Every registered family by name (each module defines ``FAMILY``)."""
    out = {}
    for mod in _FAMILY_MODULES:
        fam: TaskFamily = importlib.import_module(mod).FAMILY
        out[fam.name] = fam
    return out


def tasks() -> dict[str, TaskSpec]:
    return {name: spec for fam in families().values() for name, spec in fam.tasks.items()}


def get_task(name: str) -> TaskSpec:
    """Return the spec of a known task, or raise a :class:`LerpError` listing the known ones."""
    known = tasks()
    if name in known:
        return known[name]
    raise LerpError(f"unknown task {name!r}; known tasks: {', '.join(known)}")


def family_of(name: str) -> TaskFamily:
    return families()[get_task(name).family]


def make_env(name: str, seed: int | None = None) -> gym.Env:
    """Create a task environment (writing ``info["progress"]``); ``seed`` seeds its action space."""
    spec = get_task(name)
    os.environ.setdefault("MUJOCO_GL", "egl")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = families()[spec.family].make(spec)
    if seed is not None:
        env.action_space.seed(seed)
    return env


def make_batch(name: str, envs: list[gym.Env] | None = None, n: int = 1) -> EnvBatch:
    """``envs`` (or ``n`` new environments) of a task as an :class:`EnvBatch`, with the family's lean step for
    the task where it has one and the environments are the ones it was written for (``LERP_LEAN_STEP=0`` turns
    the lean steps off, for comparisons)."""
    spec = get_task(name)
    envs = envs if envs is not None else [make_env(name) for _ in range(n)]
    lean = families()[spec.family].lean.get(name) if os.environ.get("LERP_LEAN_STEP", "1") != "0" else None
    if lean is not None and not all(lean.fits(env.unwrapped) for env in envs):
        lean = None
    return EnvBatch(envs, lean)


@functools.cache
def task_spaces(name: str) -> tuple[gym.Space[Any], gym.Space[Any]]:
    """(observation space, action space) of a task."""
    env = make_env(name)
    obs_space, act_space = env.observation_space, env.action_space
    env.close()
    check_supported(obs_space, "observation")
    check_supported(act_space, "action")
    return obs_space, act_space


__all__ = ["EnvBatch", "TaskFamily", "TaskSpec", "families", "family_of", "get_task", "make_batch", "make_env",
           "task_spaces", "tasks"]
