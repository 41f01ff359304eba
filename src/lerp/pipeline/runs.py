"""Run folders: one per run, one subfolder per stage, a marker written last.

Layout::

    RUN/run.json                  task and seed the folder belongs to
    RUN/<stage>/config.json       the stage's resolved config and fingerprint
    RUN/<stage>/...               artifacts (npz, safetensors + json, png)
    RUN/<stage>/DONE              written last: the stage finished, with the sha256 of every file it wrote, the
                                  versions of the stack that made it (and the device it ran on) and the seconds
                                  it took (a stage gone on from a snapshot: with its earlier attempts')
    RUN/.lock, RUN/.lock.json     the lock of the process working on the folder, and who holds it

A stage is built in ``RUN/.<stage>.partial`` and renamed into place only once ``DONE`` is written,
so a stage killed half-way leaves only a partial folder, which the next attempt discards and redoes
from the start (a stage that fails with an error removes its partial folder at once). Every read of a
finished stage checks the checksums in its ``DONE``, so a truncated or altered artifact is named in one
line instead of being trusted; ``redo`` (``--redo STAGE``) or ``overwrite`` rebuilds it. One process at a
time works on a folder (:meth:`RunFolder.lock`, an OS file lock that dies with its process).

A finished stage is skipped when its fingerprint (its config plus the fingerprints of
the stages it reads) matches, refused with a clear message when it does not, and, with
``overwrite=True``, moved aside to ``RUN/.replaced/`` rather than deleted.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import shutil
import socket
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import filelock

from lerp.errors import LerpError
from lerp.io import _json_default, read_json, sha256_file, sync_dir, sync_tree, write_json
from lerp.progress import log
from lerp.stack import STACK_PACKAGES as STACK_PACKAGES  # the stack record, kept importable from here
from lerp.stack import stack_versions

MARKER = "DONE"
LOCK, LOCK_OWNER = ".lock", ".lock.json"
"""The lock file of the process working on a run folder, and the note of who holds it."""


def damaged_run_file(path: Path, problem: str) -> LerpError:
    """The error for a run folder's own ``config.json`` or ``run.json`` that cannot be read, saying what to do."""
    how = ("from the options given (and the task, seed, preset and method its finished stages were made with, where "
           "they name none)" if path.name == "config.json" else "for the run's task and seed")
    return LerpError(f"{problem}; rerun with --overwrite to rewrite {path.name} {how}, e.g. `lerp run --out "
                     f"{path.parent} --overwrite`: the finished stages made with the same settings are kept")


def resumed_seconds(stage_folder: Path) -> float:
    """The seconds the earlier attempts of a stage gone on from a snapshot had trained to it (its last resume's
    ``seconds_before`` in ``resumed.json``; 0 for a stage never resumed, or resumed from an older snapshot, and for a
    record that cannot be read: a stage's time is not worth failing the stage over)."""
    path = stage_folder / "resumed.json"
    try:
        resumes = read_json(path) if path.is_file() else []
        return float(resumes[-1].get("seconds_before", 0.0)) if resumes else 0.0
    except (LerpError, OSError, ValueError, TypeError, AttributeError, KeyError):
        return 0.0


def made_for(root: Path) -> dict[str, Any]:
    """The task and seed the finished stages of the run folder ``root`` were made for (their config records), or
    {} where none has finished: what a damaged ``run.json`` or ``config.json`` is rewritten with."""
    for marker in sorted(root.glob(f"*/{MARKER}")):
        try:
            record = json.loads((marker.parent / "config.json").read_text())
        except (OSError, ValueError):
            continue
        if isinstance(record, dict) and "task" in record and "seed" in record:
            return {"task": record["task"], "seed": int(record["seed"])}
    return {}


def stage_record(name: str, task: str, seed: int, config: dict[str, Any], inputs: dict[str, str]) -> dict[str, Any]:
    """The config record of stage ``name`` of a run of ``task`` and ``seed``: the settings it reads, its input
    stages' fingerprints (by name) and its own fingerprint, a hash of the rest."""
    record: dict[str, Any] = {"stage": name, "task": task, "seed": seed, "config": config, "inputs": inputs}
    record["fingerprint"] = fingerprint(record)
    return record


def partial_dir(root: Path, name: str) -> Path:
    """Where stage ``name`` is built until it is renamed into place."""
    return root / f".{name}.partial"


def snapshot_dir(root: Path, name: str) -> Path:
    """Where an unfinished stage keeps what it needs to go on after an interruption
    (:mod:`lerp.algorithms.snapshot`): beside the stage's partial folder, which an interruption loses."""
    return root / f".{name}.snapshot"


def file_checksums(folder: Path) -> dict[str, str]:
    """sha256 of every file below ``folder`` (but the marker), by POSIX path relative to it."""
    return {p.relative_to(folder).as_posix(): sha256_file(p) for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name != MARKER}


def stage_damage(root: Path, name: str) -> str | None:
    """What is wrong with the files of the finished stage ``root/name`` (missing, truncated, altered, added)
    against the checksums of its marker, or ``None``; a marker from before checksums is trusted."""
    folder = root / name
    try:
        marker = json.loads((folder / MARKER).read_text())
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return f"{name}/{MARKER} is corrupt"
    expected = marker.get("files") if isinstance(marker, dict) else None
    if not isinstance(marker, dict) or (expected is None and marker.get("format", 1) >= 2):
        return f"{name}/{MARKER} is corrupt"
    if expected is None:
        return None
    actual = file_checksums(folder)
    for rel, digest in expected.items():
        if rel not in actual:
            return f"{name}/{rel} is missing"
        if actual[rel] != digest:
            return f"{name}/{rel} is corrupt (its checksum differs from the one recorded when it was made)"
    extra = sorted(set(actual) - set(expected))
    return f"{name}/{extra[0]} was not written by the stage" if extra else None


def inside(base: Path, relative: str) -> Path:
    """``base / relative``, refusing a path (read from a run folder's JSON) that leaves ``base``."""
    path = (base / relative).resolve()
    if not path.is_relative_to(base.resolve()):
        raise LerpError(f"{base}: the path {relative!r} read from the run folder leaves it; refusing it")
    return path


def fingerprint(obj: Any) -> str:
    """A short stable hash of a JSON-serialisable object."""
    text = json.dumps(obj, sort_keys=True, default=_json_default)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class RunFolder:
    """A run's root folder, bound to one task and seed."""

    def __init__(self, root: str | os.PathLike[str], task: str, seed: int, mend: bool = False) -> None:
        """Open (or make) the run folder of ``task`` and ``seed``; ``mend`` (``--overwrite``): a damaged ``run.json``
        is rewritten for them instead of refused (its finished stages stay as they are)."""
        self.root = Path(root)
        self.task = task
        self.seed = seed
        self._verified: set[str] = set()
        self._lock: filelock.BaseFileLock | None = None
        meta = self.root / "run.json"
        if not meta.exists():
            foreign = self.root.exists() and any(not p.name.startswith(".") for p in self.root.iterdir())
            if foreign and not any((self.root / s / MARKER).exists() for s in _known_stage_dirs(self.root)):
                raise LerpError(f"{self.root} exists and is not a lerp run folder; use another --out")
            self.root.mkdir(parents=True, exist_ok=True)
            tmp = self.root / f".run.json.{os.getpid()}.tmp"
            try:
                write_json(tmp, {"task": task, "seed": seed, "created": time.strftime("%Y-%m-%dT%H:%M:%S")},
                           durable=True)
                try:  # two processes making one folder: the first one's name stays, and both check it below
                    os.link(tmp, meta)
                except FileExistsError:
                    pass
                except OSError:  # a file system without hard links
                    os.replace(tmp, meta)
            finally:
                tmp.unlink(missing_ok=True)
        try:
            info = read_json(meta)
            problem = None if isinstance(info, dict) and "task" in info else f"{meta} has no task"
        except LerpError as exc:  # truncated, not JSON
            info, problem = None, str(exc)
        if problem is not None and mend:
            made = made_for(self.root)
            if made and made != {"task": task, "seed": seed}:
                raise LerpError(f"{problem}; its finished stages were made for {made['task']}, seed {made['seed']}: "
                                f"rerun with --overwrite --task {made['task']} --seed {made['seed']} to rewrite it")
            info = {"task": task, "seed": seed, "created": time.strftime("%Y-%m-%dT%H:%M:%S"), "rewritten": True}
            write_json(meta, info, durable=True)
        elif problem is not None:
            raise damaged_run_file(meta, problem)
        assert isinstance(info, dict)
        if info["task"] != task:
            raise LerpError(f"run folder {self.root} was made for {info['task']}, not {task}; "
                            "use another --out")
        if int(info.get("seed", seed)) != seed:
            raise LerpError(f"run folder {self.root} was made for seed {info['seed']}, not {seed}; "
                            "use another --out")

    def stage_dir(self, name: str) -> Path:
        return self.root / name

    def is_done(self, name: str) -> bool:
        return (self.root / name / MARKER).exists()

    def require(self, name: str) -> Path:
        """The folder of a finished, intact stage, or a clear error telling which command makes or mends it."""
        if not self.is_done(name):
            raise LerpError(f"stage {name!r} has not finished in {self.root}; run `lerp {name}` "
                            f"(or `lerp run`) first")
        problem = self.damage(name)
        if problem:
            raise LerpError(f"{problem}; rerun with --redo {name}")
        return self.root / name

    def damage(self, name: str) -> str | None:
        """What is wrong with a finished stage's files, or ``None`` (checked once per process and stage)."""
        if name in self._verified:
            return None
        problem = stage_damage(self.root, name)
        if problem is None:
            self._verified.add(name)
        return problem

    @contextmanager
    def lock(self, wait: bool = False) -> Iterator[None]:
        """Hold the folder's lock; another process holding it is an error naming it (or, with ``wait``, is
        waited for). The lock is an OS file lock, released when its process ends however it ends, so the
        lock of a killed process is simply taken over; re-entrant within a process."""
        if self._lock is None:
            self._lock = filelock.FileLock(self.root / LOCK)
        owner = self.root / LOCK_OWNER
        try:
            self._lock.acquire(timeout=0)
        except filelock.Timeout:
            try:
                who = json.loads(owner.read_text())
                holder = f"pid {who.get('pid')} on {who.get('host')}, since {who.get('since')}"
            except (OSError, json.JSONDecodeError):
                holder = "another process"
            if not wait:
                raise LerpError(f"run folder {self.root} is in use by another lerp process ({holder}); wait for "
                                "it to finish or pass --wait") from None
            self._wait_for_lock(holder)
        try:
            if self._lock.lock_counter == 1:
                write_json(owner, {"pid": os.getpid(), "host": socket.gethostname(),
                                   "since": time.strftime("%Y-%m-%dT%H:%M:%S"), "command": sys.argv[1:]})
            yield
        finally:
            self._lock.release()

    WAIT_NOTE_EVERY = 60.0
    """Seconds between two lines of a process waiting for the folder's lock (``--wait``)."""

    def _wait_for_lock(self, holder: str) -> None:
        """Wait for the process holding the lock (``--wait``), saying so at once and every :attr:`WAIT_NOTE_EVERY`
        seconds."""
        assert self._lock is not None
        start = time.time()
        log(f"run folder {self.root} is in use by another lerp process ({holder}); waiting for it to finish "
            "(--wait)")
        while True:
            try:
                self._lock.acquire(timeout=self.WAIT_NOTE_EVERY)
            except filelock.Timeout:
                log(f"still waiting for run folder {self.root} ({holder}): {_minutes(time.time() - start)} so far")
                continue
            log(f"run folder {self.root} is free after {_minutes(time.time() - start)}; going on")
            return

    def stage_fingerprint(self, name: str) -> str:
        return str(read_json(self.require(name) / "config.json")["fingerprint"])

    def contents(self, name: str) -> str:
        """A digest of what the finished stage ``name`` holds (its marker's file checksums; the time it finished
        for a stage from before checksums): two builds of one fingerprint differ here, so that a learner's
        snapshot on a reward rebuilt since (``lerp reward --overwrite``) is not resumed on the new one."""
        marker = read_json(self.require(name) / MARKER)
        return fingerprint(marker.get("files") or marker.get("finished"))

    def record(self, name: str, config: dict[str, Any], inputs: list[str]) -> dict[str, Any]:
        """The config record of a stage, with its fingerprint."""
        return stage_record(name, self.task, self.seed, config, {s: self.stage_fingerprint(s) for s in inputs})

    @contextmanager
    def stage(self, name: str, config: dict[str, Any], inputs: list[str],
              overwrite: bool = False, redo: bool = False,
              stack: dict[str, str] | None = None) -> Iterator[Path | None]:
        """Run a stage: yields a fresh partial folder to fill, or ``None`` if the stage is already done.

        ``inputs`` names the stages read; their fingerprints enter this stage's fingerprint, so a stage
        built on changed inputs counts as changed too. A finished stage whose files are damaged is an
        error unless ``redo`` or ``overwrite``; ``redo`` rebuilds a finished stage whatever its state.
        ``stack``: what the marker's stack record holds beside :func:`~lerp.stack.stack_versions` (the device the
        stage ran on), read once the stage has filled its folder.
        """
        record = self.record(name, config, inputs)  # requires the inputs finished and intact
        final = self.root / name
        if (final / MARKER).exists() and not redo:
            problem = self.damage(name)
            if problem and not overwrite:
                raise LerpError(f"{problem}; rerun with --redo {name}")
            if not problem and self._unchanged(name, record, overwrite):
                yield None
                return
        partial = partial_dir(self.root, name)
        if partial.exists() and not redo and self._complete(partial, record):
            self._install(name, partial)  # finished but not renamed into place (killed, or a full disk, just then)
            yield None
            return
        if partial.exists():
            shutil.rmtree(partial)
        if final.exists():  # rebuilt (--redo, --overwrite): not resumed from a snapshot of an earlier attempt
            self.drop_snapshot(name)
        partial.mkdir(parents=True)
        start = time.time()
        try:
            write_json(partial / "config.json", record)
            yield partial
            sync_tree(partial)  # the files on disk before the marker that vouches for them
            before = resumed_seconds(partial)  # what earlier attempts of a stage gone on from a snapshot took
            write_json(partial / MARKER, {"format": 2, "seconds": round(time.time() - start + before, 2),
                                          "finished": time.strftime("%Y-%m-%dT%H:%M:%S"),
                                          "stack": {**stack_versions(), **(stack or {})},
                                          "files": file_checksums(partial)}, durable=True)
        except BaseException:  # the stage failed, or its files or marker could not be written (a full disk)
            shutil.rmtree(partial, ignore_errors=True)  # nothing half-made is left behind (or counted on)
            raise
        self._install(name, partial)

    def _complete(self, partial: Path, record: dict[str, Any]) -> bool:
        """Whether a partial folder is a finished stage of this record: its marker written, its files intact."""
        try:
            made = read_json(partial / "config.json")
        except LerpError:
            return False
        return (partial / MARKER).exists() and made.get("fingerprint") == record["fingerprint"] and \
            stage_damage(self.root, partial.name) is None

    def _install(self, name: str, partial: Path) -> None:
        """Put a finished partial folder in place of the stage (the old one, if any, kept in ``.replaced``)."""
        final = self.root / name
        self._verified.add(name)
        if final.exists():
            stamp = f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"
            backup = self.root / ".replaced" / stamp
            for k in itertools.count(2):  # two rebuilds within a second: each keeps its own
                if not backup.exists():
                    break
                backup = backup.with_name(f"{stamp}-{k}")
            backup.parent.mkdir(exist_ok=True)
            os.replace(final, backup)
        os.replace(partial, final)
        sync_dir(self.root)
        self.drop_snapshot(name)  # only once the stage it would rebuild is on disk

    def snapshot_dir(self, name: str) -> Path:
        return snapshot_dir(self.root, name)

    def drop_snapshot(self, name: str) -> None:
        from lerp.algorithms.snapshot import discard  # here: the run folder's own module needs no torch or SB3

        discard(self.snapshot_dir(name))

    def check_unchanged(self, name: str, config: dict[str, Any], inputs: list[str], overwrite: bool = False) -> bool:
        """Whether the finished stage ``name`` has this config's fingerprint; if it has not, a
        :class:`LerpError` naming what changed (or ``False`` with ``overwrite``)."""
        return self._unchanged(name, self.record(name, config, inputs), overwrite)

    def _unchanged(self, name: str, record: dict[str, Any], overwrite: bool) -> bool:
        old = read_json(self.root / name / "config.json")
        if old.get("fingerprint") == record["fingerprint"]:
            return True
        if overwrite:
            return False
        raise LerpError(f"stage {name!r} in {self.root} was made with a different config "
                        f"({describe_change(old, record)}); pass --overwrite to redo it (the old one is kept in "
                        f"{self.root / '.replaced'})")

    def check_snapshot_unchanged(self, name: str, config: dict[str, Any], inputs: list[str]) -> None:
        """Refuse (a :class:`LerpError`) to go on with the unfinished stage ``name`` where its snapshot was made with
        another config (:func:`snapshot_change`): going on would discard hours of PPO without a word."""
        change = snapshot_change(self.root, name, self.record(name, config, inputs))
        if change:
            raise LerpError(f"stage {name!r} in {self.root} was started with a different config ({change}); rerun "
                            f"with the settings it was started with to go on, or pass --overwrite to start it over")

    def seconds(self, name: str) -> float | None:
        """How long the finished stage ``name`` took (with the earlier attempts of one gone on from a snapshot)."""
        marker = self.root / name / MARKER
        return float(read_json(marker)["seconds"]) if marker.exists() else None

    def stack(self, name: str) -> dict[str, str] | None:
        """The versions of Python and of the packages that made the finished stage ``name`` (None for a stage
        finished before they were recorded)."""
        marker = self.root / name / MARKER
        return read_json(marker).get("stack") if marker.exists() else None


def _minutes(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.0f} min"


def _known_stage_dirs(root: Path) -> list[str]:
    return [p.name for p in root.iterdir() if p.is_dir()]


def describe_change(old: dict[str, Any], new: dict[str, Any]) -> str:
    """What differs between a stage's old config record and a new one: settings with their old and new values,
    changed input stages."""
    new = json.loads(json.dumps(new))  # as it would read back (tuples as lists)
    parts = []
    for key, value in new["config"].items():
        before = old.get("config", {}).get(key)
        if before == value:
            continue
        if isinstance(value, dict) and isinstance(before, dict):
            parts += [f"{key}.{k}: {before.get(k)!r} -> {v!r}" for k, v in value.items() if before.get(k) != v]
        else:
            parts.append(f"{key}: {before!r} -> {value!r}")
    for key, value in new["inputs"].items():
        if old.get("inputs", {}).get(key) != value:
            parts.append(f"input stage {key} changed")
    return "; ".join(parts) or "fingerprint differs"


def snapshot_change(root: Path, name: str, record: dict[str, Any]) -> str | None:
    """Where the unfinished stage ``name`` of the run folder ``root`` keeps a snapshot made under another
    fingerprint than ``record``'s: what differs (from the record its partial folder was started with) and how many
    steps the snapshot holds; else ``None``. A run would discard such a snapshot and start the stage over."""
    try:
        state = read_json(snapshot_dir(root, name) / "state.json")
    except LerpError:
        return None
    if not isinstance(state, dict) or state.get("fingerprint") in (None, record["fingerprint"]):
        return None
    old = state.get("record")  # kept by the snapshot; else the record its partial folder was started with
    if not isinstance(old, dict):
        try:
            old = read_json(partial_dir(root, name) / "config.json")
        except LerpError:
            old = None
    what = (describe_change(old, record) if isinstance(old, dict) and old.get("fingerprint") == state["fingerprint"]
            else "fingerprint differs")
    return f"{what}; its snapshot holds {int(state.get('timesteps', 0)):,} steps"


def copy_finished_stage(src_root: Path, dst: RunFolder, name: str, expected_fingerprint: str) -> bool:
    """Copy a finished stage from another run folder (``--reuse``) if it has the same fingerprint."""
    src = Path(src_root) / name
    if dst.is_done(name) or not (src / MARKER).exists():
        return False
    if read_json(src / "config.json").get("fingerprint") != expected_fingerprint:
        return False
    damage = stage_damage(Path(src_root), name)
    if damage:
        raise LerpError(f"--reuse {src_root}: {damage}; not copying it")
    partial = partial_dir(dst.root, name)
    if partial.exists():
        shutil.rmtree(partial)
    try:
        shutil.copytree(src, partial)
        sync_tree(partial)
    except BaseException:  # a full disk half-way: no half copy left behind
        shutil.rmtree(partial, ignore_errors=True)
        raise
    os.replace(partial, dst.root / name)
    sync_dir(dst.root)
    dst.drop_snapshot(name)  # an interrupted attempt's, now replaced by the copy
    return True
