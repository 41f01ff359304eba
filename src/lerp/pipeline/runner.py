"""Running a method's stages on a run folder (importable from :mod:`lerp.pipeline`).

``run_all(out, cfg)`` runs the stages of ``cfg.method`` in order (skipping finished ones, refusing changed
ones before touching anything) and writes the report; ``run_stage(name, run, cfg)`` runs one stage.
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path
from typing import Any

from lerp.config import Config, to_dict
from lerp.devices import select_device
from lerp.errors import LerpError
from lerp.io import write_json
from lerp.pipeline import stage as _stage
from lerp.pipeline.method import get_method
from lerp.pipeline.registry import STAGES, get_stage
from lerp.pipeline.report import write_report
from lerp.pipeline.runs import RunFolder, partial_dir
from lerp.pipeline.stage import RunOptions, Stage, check_stages


def method_stages(cfg: Config, options: RunOptions | None = None) -> list[Stage]:
    """The stages ``cfg.method`` runs, without those that need a demonstrator when demos come from a file."""
    options = options or RunOptions()
    stages = [get_stage(name) for name in get_method(cfg.method).stages]
    if options.demos_file is not None:
        stages = [s for s in stages if not s.needs_demonstrator]
    return stages


def open_run(out: str | Path, cfg: Config, mend: bool = False) -> RunFolder:
    """The run folder of ``cfg`` (``mend``: a damaged ``run.json`` rewritten, :class:`RunFolder`)."""
    return RunFolder(out, cfg.task, cfg.seed, mend)


def run_stage(name: str, run: RunFolder, cfg: Config, options: RunOptions | None = None,
              wait: bool = False) -> Path:
    """Run one stage by name (its inputs must have finished) and return its folder."""
    options = options or RunOptions()
    stage = get_stage(name)
    select_device(cfg.device)  # a device this machine lacks is refused before anything runs
    with run.lock(wait):
        check_stages([stage], run, cfg, options)
        write_json(run.root / "config.json", to_dict(cfg))
        _stage.run_stage(stage, run, cfg, options)
        return run.stage_dir(name)


def run_all(out: str | Path, cfg: Config, overwrite: bool = False, reuse: str | Path | None = None,
            demos_file: str | None = None, until: str | None = None, redo: tuple[str, ...] = (),
            wait: bool = False) -> dict[str, Any]:
    """Run every stage of ``cfg.method`` (skipping finished ones) and write the report; returns ``report.json``.

    With ``until`` the run stops after that stage (e.g. ``"reward"`` for a reward-inference study that
    needs no RL); the report then holds what is there. A finished stage made with another config is
    refused before anything runs or is saved (``overwrite=True`` redoes it). ``redo`` names stages to
    rebuild (a damaged one); every stage built in this run (redone, overwritten) has the stages that read it
    rebuilt after it. ``wait`` waits for another process working on the folder instead of refusing."""
    options = RunOptions(demos_file, overwrite, Path(reuse) if reuse is not None else None, frozenset(redo))
    stages = method_stages(cfg, options)
    names = [s.name for s in stages]
    for name in (until, *redo):
        if name is not None and name not in names:
            raise LerpError(f"unknown stage {name!r}; the stages of {cfg.method} are: {', '.join(names)}")
    if reuse is not None and not (Path(reuse) / "config.json").is_file():  # else no stage would be found there
        raise LerpError(f"--reuse {reuse} is not a lerp run folder (no config.json)")
    select_device(cfg.device)  # a device this machine lacks is refused before the folder is touched
    run = open_run(out, cfg, mend=overwrite)
    with run.lock(wait):
        check_stages(stages, run, cfg, options)
        write_json(run.root / "config.json", to_dict(cfg))
        rebuilt: set[str] = set()
        skipped: list[str] = []  # finished before: said in one line, before the next stage that runs
        for k, stage in enumerate(stages):
            if set(stage.inputs_of(cfg)) & rebuilt:  # made from what was just rebuilt: redone, whatever its state
                options = dataclasses.replace(options, redo=options.redo | {stage.name})
                run.drop_snapshot(stage.name)  # an interrupted attempt's snapshot was made on the old inputs
            was_done = run.is_done(stage.name)
            if _will_build(run, stage, cfg, options):
                _say_skipped(skipped)
            if _stage.run_stage(stage, run, cfg, options):
                rebuilt.add(stage.name)
            elif was_done:
                skipped.append(stage.name)
            if stage.name == until:
                _forget_stale(run, cfg, stages[k + 1:], rebuilt)
                break
        _say_skipped(skipped)
        return write_report(run, cfg)


def _will_build(run: RunFolder, stage: Stage, cfg: Config, options: RunOptions) -> bool:
    """Whether :func:`~lerp.pipeline.stage.run_stage` is to build ``stage`` (not skip it as finished)."""
    if not run.is_done(stage.name) or stage.name in options.redo:
        return True
    if not options.overwrite:  # a changed one was refused before anything ran
        return False
    conf, inputs = stage.record(cfg, options)
    return bool(run.damage(stage.name)) or not run.check_unchanged(stage.name, conf, list(inputs), overwrite=True)


def _say_skipped(skipped: list[str]) -> None:
    """One line naming the finished stages a run went past (and forgets them)."""
    if skipped:
        _stage.log(f"skipped {len(skipped)} stage{'s' * (len(skipped) > 1)} finished before: {', '.join(skipped)}")
        skipped.clear()


def _forget_stale(run: RunFolder, cfg: Config, later: list[Stage], rebuilt: set[str]) -> None:
    """Stages not run now (``--until``) that read, directly or not, one rebuilt now: an interrupted attempt of
    theirs (a snapshot, a finished partial folder) was made on the old inputs and must not be gone on from.
    A finished one is left as it is (``--redo X --until X`` rebuilds up to X only; ``--redo`` it to follow)."""
    stale = set(rebuilt)
    for stage in later:
        if set(stage.inputs_of(cfg)) & stale:
            stale.add(stage.name)
            run.drop_snapshot(stage.name)
            shutil.rmtree(partial_dir(run.root, stage.name), ignore_errors=True)


__all__ = ["STAGES", "RunFolder", "RunOptions", "method_stages", "open_run", "run_all", "run_stage"]
