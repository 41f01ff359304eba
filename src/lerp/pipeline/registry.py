"""The registry of every stage by name (:data:`STAGES`), and the core stages, those of the preference pipeline,
as declarations (:data:`CORE_STAGES`).

demonstrator -> demos -> (unseen) -> bc -> rollouts -> pairs -> reward -> rl -> eval

A declaration is a :class:`~lerp.pipeline.stage.Stage` whose code is named, ``"module:function"``, not imported:
the core stages' functions are :mod:`lerp.pipeline.stages`', a method's in the module its declaration names.
This module, the method registry and the methods' declarations import no torch, Stable-Baselines3 or Ray, so the
command line's parser reads every stage's name, help and settings without them; a stage's code is imported when
the stage is built (:meth:`~lerp.pipeline.stage.Stage.code`).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence

from lerp.errors import LerpError
from lerp.pipeline.method import Method, methods
from lerp.pipeline.stage import Stage

_CODE = "lerp.pipeline.stages"
"""The module of the core stages' functions."""

CORE_STAGES: tuple[Stage, ...] = (
    Stage("demonstrator", "train the partially trained PPO demonstrator on the true reward (keeps checkpoints)",
          f"{_CODE}:_demonstrator", reads=("ppo", "demonstrator", "demos.deterministic"), version=2,
          needs_demonstrator=True),
    Stage("demos", "record demonstrations with the demonstrator, or import them with --demos FILE.npz",
          f"{_CODE}:_demos", reads=("demos",), inputs=("demonstrator",), version=2,
          from_file=f"{_CODE}:_demos_from_file"),
    Stage("unseen", "roll out the demonstrator's later checkpoints (better 'unseen' agents for lerp analyze)",
          f"{_CODE}:_unseen", reads=("unseen", "eval.max_steps"), inputs=("demonstrator",), version=2,
          needs_demonstrator=True),
    Stage("bc", "behavioural cloning with early stopping (--demos FILE.npz to bring your own)", f"{_CODE}:_bc",
          reads=("bc",), inputs=("demos",), version=2),
    Stage("rollouts", "noise-injected rollouts of BC, eq. (10), at every --noise-levels", f"{_CODE}:_rollouts",
          reads=("rollouts",), inputs=("bc",), version=2),
    Stage("pairs", "ranked snippet pairs with their noise labels", f"{_CODE}:_pairs",
          reads=("pairs", "reward.ensemble"), inputs=("rollouts",), version=2),
    Stage("reward", "train the reward ensemble with --objective (`lerp methods` lists them)", f"{_CODE}:_reward",
          reads=("reward",), inputs=("pairs",), version=3),
    Stage("rl", "PPO on the learned reward (the ground truth is hidden from the learner)", f"{_CODE}:_rl",
          reads=("ppo", "rl", "eval.deterministic", "eval.max_steps"), inputs=("@reward", "@init"), version=2),
    Stage("eval", "ground-truth evaluation of the learned policy, BC and a random policy", f"{_CODE}:_eval",
          reads=("eval", "method"), inputs=("@policy", "bc"), version=2),
)
"""The preference pipeline's stages, in order (:data:`~lerp.pipeline.method.PREFERENCE_STAGES`); every method
runs some of them."""


def _listed(core: Sequence[Stage], known: Mapping[str, Method]) -> dict[str, Stage]:
    """The core stages, then every method's own stages (one object per name), by name."""
    out: dict[str, Stage] = {}
    for stage in (*core, *(s for m in known.values() for s in m.own_stages)):
        if out.get(stage.name, stage) is not stage:
            raise ValueError(f"stage {stage.name!r} is registered twice")
        out[stage.name] = stage
    return out


class StageRegistry(Mapping[str, Stage]):
    """Every stage by name: the core stages, then those of every method (``Method.own_stages``) in the order of
    :func:`~lerp.pipeline.method.methods`, read when first looked up (and again when the methods are). A stage
    set here (:func:`register`, or one put in place of another under its name) comes before the listed one."""

    def __init__(self, core: Sequence[Stage]) -> None:
        self._core = tuple(core)
        self._listed: dict[str, Stage] = {}
        self._listed_from: dict[str, Method] | None = None
        self._set: dict[str, Stage] = {}

    def _stages(self) -> dict[str, Stage]:
        known = methods()
        if known is not self._listed_from:
            self._listed, self._listed_from = _listed(self._core, known), known
        return {**self._listed, **self._set}

    def __getitem__(self, name: str) -> Stage:
        return self._stages()[name]

    def __setitem__(self, name: str, stage: Stage) -> None:
        self._set[name] = stage

    def __iter__(self) -> Iterator[str]:
        return iter(self._stages())

    def __len__(self) -> int:
        return len(self._stages())


STAGES = StageRegistry(CORE_STAGES)


def register(stage: Stage) -> Stage:
    """Add a stage no method lists (a method's own stages are in its ``Method.own_stages``)."""
    if stage.name in STAGES and STAGES[stage.name] is not stage:
        raise ValueError(f"stage {stage.name!r} is registered twice")
    STAGES[stage.name] = stage
    return stage


def get_stage(name: str) -> Stage:
    if name not in STAGES:
        raise LerpError(f"unknown stage {name!r}; stages: {', '.join(STAGES)}")
    return STAGES[name]


__all__ = ["CORE_STAGES", "STAGES", "StageRegistry", "get_stage", "register"]
