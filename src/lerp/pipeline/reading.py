"""Reading a finished run folder from outside the pipeline (the wrappers, the policy export, Minari export).

:func:`read_run` opens an existing folder without creating anything, rebuilding the run's config from its
``config.json`` as every command does.
"""

from __future__ import annotations

from pathlib import Path

from lerp.config import Config, from_dict
from lerp.errors import LerpError
from lerp.io import read_json
from lerp.pipeline.runs import RunFolder


def read_run(root: str | Path) -> tuple[RunFolder, Config]:
    """The run folder ``root`` and its config; a :class:`LerpError` when it is not one."""
    root = Path(root)
    if not (root / "config.json").is_file() or not (root / "run.json").is_file():
        raise LerpError(f"{root} is not a lerp run folder (no config.json and run.json)")
    cfg = from_dict(read_json(root / "config.json"))
    return RunFolder(root, cfg.task, cfg.seed), cfg


def is_run(root: str | Path) -> bool:
    """Whether ``root`` looks like a run folder (without reading it)."""
    return (Path(root) / "config.json").is_file() and (Path(root) / "run.json").is_file()


__all__ = ["is_run", "read_run"]
