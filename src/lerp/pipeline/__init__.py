"""Running a method's stages on a run folder.

``run_all(out, cfg)`` runs the stages of ``cfg.method`` in order (skipping finished ones, refusing changed
ones before touching anything) and writes the report; ``run_stage(name, run, cfg)`` runs one stage.

The package's modules, bottom to top: :mod:`~lerp.pipeline.runs` (run folders), :mod:`~lerp.pipeline.method`
(the Method type and the registry of methods), :mod:`~lerp.pipeline.stage` (the Stage type and its runner),
:mod:`~lerp.pipeline.registry` (the core stages declared and the registry of every stage),
:mod:`~lerp.pipeline.helpers` (what stages share), :mod:`~lerp.pipeline.stages` (the core stages' code),
:mod:`~lerp.pipeline.report` (a run's report) and :mod:`~lerp.pipeline.runner` (the names here).
The names here are the runner's, imported on first use. The registries of methods and stages, which the command
line reads before it knows what to run, hold declarations that name their stages' code (``"module:function"``)
and are imported without torch, Stable-Baselines3 or the stages' code, which a stage imports when it is built.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from lerp.pipeline.runner import STAGES, RunFolder, RunOptions, method_stages, open_run, run_all, run_stage

__all__ = ["STAGES", "RunFolder", "RunOptions", "method_stages", "open_run", "run_all", "run_stage"]


def __getattr__(name: str) -> Any:
    """The runner's names (:data:`__all__`), from :mod:`lerp.pipeline.runner` when first asked for."""
    if name in __all__:
        return getattr(importlib.import_module("lerp.pipeline.runner"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
