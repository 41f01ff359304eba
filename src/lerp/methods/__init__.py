"""The registry of methods: what ``lerp run --method NAME`` runs, as a list of stages.

Every preference objective (:mod:`lerp.rewards.objectives`: drex, lerp, lerp-l, less, ...) is a method
of the same stage list, differing only in the reward stage's objective. A method of another shape
(GAIL trains its reward with the policy, SSRR fits a curve to noise levels) is one module defining
``METHOD`` (and the stages it adds, :mod:`lerp.pipeline.stage`), listed in ``_PLUGINS``.

A method may bring its own settings: a frozen dataclass (``Method.options``, fields made with
``lerp.config.setting``, documented like the core sections') that becomes the config section named after
the method (``--gail-...`` options, ``cfg.method_options`` in a run of that method, ``"method_options"`` in
a stage's ``reads``), with per-preset values from ``Method.preset_options``.
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from lerp.errors import LerpError

PREFERENCE_STAGES = ("demonstrator", "demos", "unseen", "bc", "rollouts", "pairs", "reward", "rl", "eval")
"""demonstrator -> demos -> (unseen) -> bc -> noise rollouts -> ranked pairs -> reward -> PPO -> evaluation."""

_PLUGINS: tuple[str, ...] = ("lerp.methods.gail", "lerp.methods.airl", "lerp.methods.ssrr", "lerp.methods.me_irl",
                               "lerp.methods.giril", "lerp.methods.simple")


@dataclass(frozen=True)
class Method:
    """A method: its name, one line for ``lerp methods``, and the stages it runs in order."""

    name: str
    summary: str
    stages: tuple[str, ...]
    objective: str | None = None
    """The preference objective of the reward stage, for methods built on the preference stages."""
    policy_stage: str | None = "rl"
    """The stage whose ``policy.{safetensors,json}`` the eval stage evaluates (``"bc"``: the BC policy;
    None: the uniform random policy)."""
    reward_stage: str | None = "reward"
    """The stage whose ``model.{safetensors,json}`` is the method's learned reward (for ``lerp analyze``)."""
    options: type | None = None
    """The method's own settings: a frozen dataclass, the config section named after the method."""
    preset_options: Callable[[str, Any], dict[str, Any]] | None = None
    """(preset, task spec) -> values of ``options`` fields for that preset."""
    defaults: tuple[tuple[str, str, Any], ...] = ()
    """(section, field, value): the method's values of core settings, above the preset's and below the
    user's (GAIL's learner is rewarded with the softplus of the discriminator's logit)."""
    vector_only: str = ""
    """Why the method cannot run on image observations (empty: it can); a run on such a task is refused
    before anything starts, with this reason."""
    builds_on: str | None = None
    """A method whose finished run this one continues (``--reuse``) when both are in a sweep: SSRR's first
    step is AIRL's stage."""

    @property
    def section(self) -> str:
        """The name of the method's config section (and the prefix of its options)."""
        return self.name.replace("-", "_")


@functools.cache
def methods() -> dict[str, Method]:
    from lerp.rewards.objectives import objectives

    out = {o.name: Method(o.name, o.summary, PREFERENCE_STAGES, objective=o.name) for o in objectives().values()}
    for name in _PLUGINS:
        mod = importlib.import_module(name)
        for m in getattr(mod, "METHODS", None) or (mod.METHOD,):
            out[m.name] = m
    return out


def get_method(name: str) -> Method:
    known = methods()
    if name not in known:
        raise LerpError(f"unknown method {name!r}; choose one of {', '.join(known)} (`lerp methods` lists them)")
    return known[name]
