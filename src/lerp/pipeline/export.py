"""A finished run's episodes written for other tools: ``lerp export RUN --minari``.

:func:`export_run` writes a run's demonstrations, noise rollouts and held-out noise rollouts as the Minari datasets
``<prefix>/demos-v0``, ``<prefix>/rollouts-v0`` and ``<prefix>/heldout-v0`` (:func:`lerp.data.minari_io.export`: the
noise level eta of every episode in its metadata).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

from lerp.data import minari_io
from lerp.data import trajectories as tj
from lerp.errors import LerpError
from lerp.pipeline.helpers import load_demos, load_rollouts
from lerp.pipeline.reading import read_run

SPLITS = ("demos", "rollouts", "heldout")
"""The episode sets :func:`export_run` writes: demonstrations, noise rollouts, held-out noise rollouts."""


def default_prefix(root: Path, task: str) -> str:
    """The dataset ids' namespace for a run folder: ``lerp/<task>/<folder name>`` (characters Minari does not
    take replaced by ``_``)."""
    clean = lambda s: re.sub(r"[^-\w]", "_", s)  # noqa: E731
    return "/".join(["lerp", *(clean(part) for part in task.split("/")), clean(root.resolve().name)])


def export_run(root: str | Path, prefix: str | None = None, store_root: str | Path | None = None,
               splits: Sequence[str] = SPLITS, overwrite: bool = False) -> dict[str, Path]:
    """Write the finished episode sets of a run folder (``splits``: demonstrations, noise rollouts, held-out noise
    rollouts) as the Minari datasets ``<prefix>/<split>-v0``; returns {dataset id: folder}. A split whose stage has
    not finished is an error, but ``heldout`` (a run may keep none) is skipped where the folder has none."""
    run, cfg = read_run(root)
    prefix = (prefix or default_prefix(run.root, cfg.task)).strip("/")
    unknown = [s for s in splits if s not in SPLITS]
    if unknown:
        raise LerpError(f"unknown episode set(s) {', '.join(unknown)}; choose from {', '.join(SPLITS)}")
    sets: dict[str, list[tj.Trajectory]] = {}
    for split in splits:
        trajs = load_demos(run) if split == "demos" else load_rollouts(run, split)
        if trajs:
            sets[split] = trajs
        elif split != "heldout":
            raise LerpError(f"{run.root}: no {split} to export")
    what = {"demos": "demonstrations", "rollouts": "noise-injected rollouts of BC (eta per episode)",
            "heldout": "held-out noise-injected rollouts of BC (eta per episode)"}
    out = {}
    for split, trajs in sets.items():
        dataset_id = f"{prefix}/{split}-v0"
        description = f"lerp run {run.root.name} ({cfg.task}, method {cfg.method}, seed {cfg.seed}): {what[split]}"
        out[dataset_id] = minari_io.export(trajs, dataset_id, cfg.task, description, store_root, overwrite)
    return out


__all__ = ["SPLITS", "default_prefix", "export_run"]
