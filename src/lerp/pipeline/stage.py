"""The Stage type and the one runner that every stage goes through.

A :class:`Stage` names the config it reads, the stages whose outputs it reads and a code version; its
``run`` function (or ``"module:function"``, where the function is: imported only when the stage is built, so
that a stage is declared without its libraries) only fills a fresh folder. :func:`run_stage` does the rest
for every stage alike: the fingerprint (the stage's code version, the settings it reads and its inputs'
fingerprints), skipping a finished stage, refusing a changed one (or replacing it with ``--overwrite``),
copying a matching stage from another run (``--reuse``), the ``DONE`` marker and the timing
(:class:`~lerp.pipeline.runs.RunFolder`).
"""

from __future__ import annotations

import dataclasses
import importlib
import zlib
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

from threadpoolctl import threadpool_limits

from lerp.config import Config, fingerprint_view
from lerp.errors import LerpError
from lerp.io import read_json
from lerp.pipeline.method import get_method
from lerp.pipeline.runs import MARKER, RunFolder, copy_finished_stage, describe_change, snapshot_change, stage_record
from lerp.progress import log

if TYPE_CHECKING:
    import torch

    from lerp.algorithms.ppo import Snapshotting


_F = TypeVar("_F", bound=Callable[..., Any])


def _resolved(ref: _F | str) -> _F:
    """``ref``, or the function it names, ``"module:function"``, from its module (imported now)."""
    if not isinstance(ref, str):
        return ref
    module, _, name = ref.partition(":")
    function: _F = getattr(importlib.import_module(module), name)
    return function


def stage_seed(seed: int, stage: str) -> int:
    """A seed per stage, so stages draw independent streams from one run seed."""
    return (seed * 1_000_003 + zlib.crc32(stage.encode())) % (2**31 - 1)


@dataclass(frozen=True)
class RunOptions:
    """How a run is carried out (not what it computes): these never enter a fingerprint."""

    demos_file: str | None = None
    """Demonstrations to import instead of training a demonstrator."""
    overwrite: bool = False
    reuse: Path | None = None
    """Another run folder to copy finished stages with identical fingerprints from."""
    redo: frozenset[str] = frozenset()
    """Stages to rebuild even though they finished (``--redo``: a damaged stage and what depends on it)."""


@dataclass(frozen=True)
class StageContext:
    """What a stage's ``run`` function gets: the run, its config, the folder to fill and its seed."""

    run: RunFolder
    cfg: Config
    out: Path
    options: RunOptions
    stage: Stage
    stack: dict[str, str] = field(default_factory=dict)
    """What the stage adds to the stack record of its ``DONE`` marker (:func:`run_stage`: ``device``)."""

    @property
    def device(self) -> torch.device:
        """The device this stage's networks train on (``cfg.device``, :func:`lerp.devices.select_device`), noted
        as the stage's ``device`` in its marker's stack record; a stage that never asks computes on the CPU."""
        from lerp.devices import describe_device, select_device  # here: the parser imports this module, not torch

        device = select_device(self.cfg.device)
        self.stack["device"] = describe_device(device)
        return device

    @property
    def seed(self) -> int:
        return stage_seed(self.cfg.seed, self.stage.name)

    def drawn_seed(self, draw: int) -> int:
        """The stage's seed for its ``draw``-th stream on the same inputs (``reward.draw``, ``rl.draw``): 0 is
        :attr:`seed`, any other value an independent one."""
        return self.seed if draw == 0 else stage_seed(self.cfg.seed, f"{self.stage.name}#draw{draw}")

    @property
    def snapshot(self) -> Path:
        """Where this stage may keep snapshots to go on from after an interruption (deleted when it finishes)."""
        return self.run.snapshot_dir(self.stage.name)

    @property
    def fingerprint(self) -> str:
        """This stage's fingerprint (its config record, written before it runs)."""
        return str(read_json(self.out / "config.json")["fingerprint"])

    def snapshotting(self, every: int) -> Snapshotting:
        """Where and how often this stage's PPO keeps snapshots, tied to this stage's config record (its
        fingerprint, kept in each snapshot with the record) and what its inputs hold."""
        from lerp.algorithms.ppo import Snapshotting

        record = read_json(self.out / "config.json")
        return Snapshotting(self.snapshot, every, str(record["fingerprint"]), self.input_contents, record)

    @property
    def input_contents(self) -> dict[str, str]:
        """What the input stages hold, by name (:meth:`RunFolder.contents`): a snapshot is kept with them."""
        return {name: self.run.contents(name) for name in read_json(self.out / "config.json")["inputs"]}

    def input(self, name: str) -> Path:
        """The folder of a finished stage this one reads."""
        return self.run.require(name)

    def log(self, msg: str) -> None:
        log(f"{self.stage.name}: {msg}")

    def log_resumes(self) -> None:
        """Say where the stage's PPO went on from its snapshot, if it did (``resumed.json``, written by
        :func:`~lerp.algorithms.ppo.train_ppo`): the last step, and every one after more than one interruption."""
        if (self.out / "resumed.json").exists():
            steps = [int(r["from_timesteps"]) for r in read_json(self.out / "resumed.json")]
            self.log(f"went on from its snapshot at step {steps[-1]}" + (
                f" (interrupted {len(steps)} times, gone on from steps {', '.join(map(str, steps))})"
                if len(steps) > 1 else ""))


@dataclass(frozen=True)
class Stage:
    """One pipeline stage."""

    name: str
    help: str
    """One line for ``lerp --help`` and the stage's subcommand."""
    run: Callable[[StageContext], None] | str
    """What fills the stage's folder: a function, or where one is, ``"module:function"`` (as an entry point names
    it), imported when the stage runs (:meth:`code`). A declared stage names its code so, and the registries are
    read (by the command line's parser too) without the implementation and the libraries it imports."""
    reads: tuple[str, ...] = ()
    """Config it depends on: sections (``"bc"``) or single fields (``"demos.deterministic"``). ``threads`` and
    ``device`` are never among them: how a stage computes, not what, so that a stage finished on one machine is
    skipped, or gone on with, on another."""
    inputs: tuple[str, ...] = ()
    """Stages whose outputs it reads (their fingerprints enter this one's); ``"@reward"`` and ``"@policy"``
    stand for the run's method's reward and policy stages (``Method.reward_stage``, ``.policy_stage``),
    ``"@init"`` for BC's stage where the learner starts from BC (``rl.learner_init``) and for nothing otherwise."""
    version: int = 1
    """Code version: bump it when a change of the stage's code changes what it writes."""
    from_file: Callable[[Config, str], tuple[dict[str, Any], tuple[str, ...]]] | str | None = None
    """For a stage that can import a user's file (``--demos``): its config record and inputs then (a function, or
    ``"module:function"`` as :attr:`run`)."""
    needs_demonstrator: bool = False
    """Skipped when the demonstrations come from a file (there is no demonstrator)."""
    option_fields: type | None = None
    """The method options this stage reads, as a dataclass whose fields are a subset of the run's method
    options (``None``: all of them); e.g. AIRL's stage reads AIRL's options only, so that SSRR, whose first
    step it is, reuses a finished AIRL run's stage."""

    def code(self) -> Callable[[StageContext], None]:
        """The function that fills the stage's folder (:attr:`run`), its module imported now where ``run`` names
        one: the runner asks for it when the stage is to be built (:func:`run_stage`)."""
        return _resolved(self.run)

    def record(self, cfg: Config, options: RunOptions) -> tuple[dict[str, Any], tuple[str, ...]]:
        """The config record that enters the fingerprint, and the input stages."""
        if options.demos_file is not None and self.from_file is not None:
            from_file, inputs = _resolved(self.from_file)(cfg, options.demos_file)
            return {"version": self.version, **from_file}, inputs
        conf: dict[str, Any] = {"version": self.version}
        for key in self.reads:
            section, _, field_name = key.partition(".")
            value = getattr(cfg, section)
            if field_name and dataclasses.is_dataclass(value):
                view = fingerprint_view(value)
                if field_name in view:  # not an added setting at its default (config.setting)
                    conf[key] = view[field_name]
                elif not hasattr(value, field_name):
                    raise KeyError(f"stage {self.name!r} reads {key!r}, which the config does not have")
            elif field_name:
                conf[key] = value
            else:
                conf[key] = fingerprint_view(value) if dataclasses.is_dataclass(value) else value
                if key == "method_options" and self.option_fields is not None:
                    kept = {f.name for f in dataclasses.fields(self.option_fields)}
                    conf[key] = {k: v for k, v in conf[key].items() if k in kept}
        return conf, self.inputs_of(cfg)

    def inputs_of(self, cfg: Config) -> tuple[str, ...]:
        """The input stages of this stage in a run of ``cfg``'s method."""
        m = get_method(cfg.method)
        names = {"@reward": m.reward_stage, "@policy": m.policy_stage,
                 "@init": "bc" if cfg.rl.learner_init == "bc" else ""}
        return tuple(n for n in (names.get(s, s) for s in self.inputs) if n)


@contextmanager
def limited_threads(threads: int) -> Iterator[None]:
    """At most ``threads`` threads for torch and for numpy's BLAS while a stage runs.

    Without the BLAS limit, OpenBLAS starts a thread per core for the reward ensemble's matmuls once a
    batch passes 8 rows or so, and two runs side by side (a sweep on two cores) then fight over the cores:
    PPO on 16 environments ran at 2.1k instead of 4.5k steps/s here."""
    import torch  # here: the stages' registry is read by the command line's parser, which imports no torch

    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        with threadpool_limits(limits=threads):
            yield
    finally:
        torch.set_num_threads(before)


def run_stage(stage: Stage, run: RunFolder, cfg: Config, options: RunOptions) -> bool:
    """Run one stage (or skip it, or copy it with ``--reuse``); whether it was built now."""
    conf, inputs = stage.record(cfg, options)
    if (options.reuse is not None and not run.is_done(stage.name) and stage.name not in options.redo
            and all(run.is_done(s) for s in inputs)):
        fp = run.record(stage.name, conf, list(inputs))["fingerprint"]
        if copy_finished_stage(Path(options.reuse), run, stage.name, fp):
            log(f"{stage.name}: reused from {options.reuse}")
    built = False
    was_done = run.is_done(stage.name)
    stack = {"device": "cpu"}  # until the stage asks for its device (StageContext.device)
    with run.stage(stage.name, conf, list(inputs), options.overwrite, stage.name in options.redo, stack) as out:
        if out is not None:
            with limited_threads(cfg.threads):
                stage.code()(StageContext(run, cfg, out, options, stage, stack))
            built = True
    return built or (not was_done and run.is_done(stage.name))  # put in place from its finished partial folder


def check_stages(stages: list[Stage], run: RunFolder, cfg: Config, options: RunOptions) -> None:
    """Refuse before anything is run or saved if a finished stage was made with another config (the
    same check :meth:`RunFolder.stage` makes, done for every stage up front), or an unfinished one keeps a snapshot
    made with another config (which the stage would discard)."""
    if options.overwrite:
        return
    for stage in stages:
        conf, inputs = stage.record(cfg, options)
        if stage.name in options.redo or set(inputs) & options.redo or not all(
                run.is_done(s) and not run.damage(s) for s in inputs):
            continue
        if run.is_done(stage.name) and not run.damage(stage.name):
            run.check_unchanged(stage.name, conf, list(inputs))
        elif not run.is_done(stage.name):  # a snapshot of another config would be discarded
            run.check_snapshot_unchanged(stage.name, conf, list(inputs))


def changed_stages(folder: Path, cfg: Config, stages: Sequence[Stage],
                   options: RunOptions | None = None) -> dict[str, str]:
    """The finished stages of the run folder ``folder`` (among ``stages``, in their order) that a fresh run of
    ``cfg`` would not take as its own, and its unfinished ones whose snapshot such a run would discard
    (:func:`~lerp.pipeline.runs.snapshot_change`): each with what differs (a setting's old and new value, or a
    changed input stage).

    The fingerprints a fresh run would give its stages are computed in order without a folder, each stage's from
    the fresh fingerprints of its inputs, so that a change upstream shows in every stage built on it. A stage
    whose ``config.json`` cannot be read is damaged, not changed, and left out here. ``lerp sweep`` lists these
    folders (``--plan``) and remakes them on request (``--remake-stale``)."""
    options = options or RunOptions()
    fresh: dict[str, str] = {}
    changed: dict[str, str] = {}
    for stage in stages:
        name = stage.name
        conf, inputs = stage.record(cfg, options)
        record = stage_record(name, cfg.task, cfg.seed, conf, {s: fresh.get(s, "") for s in inputs})
        fresh[name] = record["fingerprint"]
        if not (folder / name / MARKER).exists():
            if (change := snapshot_change(folder, name, record)) is not None:
                changed[name] = change  # an unfinished stage's snapshot, which a run would discard
            continue
        try:
            old = read_json(folder / name / "config.json")
        except LerpError:  # a damaged stage: the run reports it (and redoes it with --redo), not a changed config
            continue
        if isinstance(old, dict) and old.get("fingerprint") != record["fingerprint"]:
            changed[name] = describe_change(old, record)
    return changed
