"""The registry of methods: what ``lerp run --method NAME`` runs, as a list of stages.

Every preference objective (:mod:`lerp.rewards.objectives`: drex, lerp, lerp-l, less, ...) is a method
of the same stage list, differing only in the reward stage's objective. A method of another shape
(GAIL trains its reward with the policy, SSRR fits a curve to noise levels) is one module defining
``METHOD`` (and the stages it adds, :mod:`lerp.pipeline.stage`), listed in ``_PLUGINS``.
"""

from __future__ import annotations

import functools
import importlib
from dataclasses import dataclass

from lerp.errors import LerpError

PREFERENCE_STAGES = ("demonstrator", "demos", "unseen", "bc", "rollouts", "pairs", "reward", "rl", "eval")
"""demonstrator -> demos -> (unseen) -> bc -> noise rollouts -> ranked pairs -> reward -> PPO -> evaluation."""

_PLUGINS: tuple[str, ...] = ()


@dataclass(frozen=True)
class Method:
    """A method: its name, one line for ``lerp methods``, and the stages it runs in order."""

    name: str
    summary: str
    stages: tuple[str, ...]
    objective: str | None = None
    """The preference objective of the reward stage, for methods built on the preference stages."""
    policy_stage: str = "rl"
    """The stage whose ``policy.{safetensors,json}`` the eval stage evaluates."""


@functools.cache
def methods() -> dict[str, Method]:
    from lerp.rewards.objectives import objectives

    out = {o.name: Method(o.name, o.summary, PREFERENCE_STAGES, objective=o.name) for o in objectives().values()}
    for mod in _PLUGINS:
        m: Method = importlib.import_module(mod).METHOD
        out[m.name] = m
    return out


def get_method(name: str) -> Method:
    known = methods()
    if name not in known:
        raise LerpError(f"unknown method {name!r}; choose one of {', '.join(known)} (`lerp methods` lists them)")
    return known[name]
