"""The Method type and the registry of methods: what ``lerp run --method NAME`` runs, as a list of stages.

Every preference objective (:mod:`lerp.rewards.objectives`: drex, lerp, lerp-l, less, ...) is a method
of the same stage list, :data:`PREFERENCE_STAGES`, differing only in the reward stage's objective. A method
of another shape (GAIL trains its reward with the policy, SSRR fits a curve to noise levels) is a plugin: one
module of :mod:`lerp.methods` defining ``METHOD`` (or ``METHODS``) with the stages it brings
(``Method.own_stages``), listed in ``_PLUGINS``. The plugins import this module; it imports them by name only,
when the registry is first read. A plugin declares its stages, each naming its code (``Stage.run`` as
``"module:function"``), and imports no torch or Stable-Baselines3: the command line's parser reads this
registry.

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
from typing import TYPE_CHECKING, Any

from lerp.errors import LerpError
from lerp.rewards.objectives import objectives

if TYPE_CHECKING:  # the Stage type only: a stage's module imports this one
    from lerp.pipeline.stage import Stage

PREFERENCE_STAGES = ("demonstrator", "demos", "unseen", "bc", "rollouts", "pairs", "reward", "rl", "eval")
"""demonstrator -> demos -> (unseen) -> bc -> noise rollouts -> ranked pairs -> reward -> PPO -> evaluation."""

_PLUGINS: tuple[str, ...] = ("lerp.methods.gail", "lerp.methods.airl", "lerp.methods.ssrr", "lerp.methods.me_irl",
                               "lerp.methods.giril", "lerp.methods.simple")
"""The modules of the methods of another shape than the preference methods, in the order ``lerp methods`` lists
them."""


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
    own_stages: tuple[Stage, ...] = ()
    """The stages the method brings beside the core ones (:mod:`lerp.pipeline.stages`), which the stage
    registry reads; each is made once, in its method's module (AIRL's stage, SSRR's first step too, is listed by
    both)."""
    one_policy_mode: bool = False
    """Whether the method's policy has one mode (BC acts with its mean action, random samples): its evaluation
    has no other mode, and a table shows it in the mode it reports."""
    makes_shared_folder: bool = False
    """Whether a sweep makes each (task, seed)'s shared stages (those up to ``pairs``, which every method of the
    grid copies) with a run of this method: its stages up to there read no setting of a method. One method has
    it (:func:`shared_folder_method`)."""

    @property
    def section(self) -> str:
        """The name of the method's config section (and the prefix of its options)."""
        return self.name.replace("-", "_")


@functools.cache
def methods() -> dict[str, Method]:
    """Every method by name: the preference methods (one per objective), then the plugins' methods."""
    out = {o.name: Method(o.name, o.summary, PREFERENCE_STAGES, objective=o.name, makes_shared_folder=o.name == "lerp")
           for o in objectives().values()}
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


def shared_folder_method() -> Method:
    """The method whose run makes a sweep's shared folder (``Method.makes_shared_folder``)."""
    return next(m for m in methods().values() if m.makes_shared_folder)
