"""Run folders: one per run, one subfolder per stage, a marker written last.

Layout::

    RUN/run.json                  task and seed the folder belongs to
    RUN/<stage>/config.json       the stage's resolved config and fingerprint
    RUN/<stage>/...               artifacts (npz, safetensors + json, png)
    RUN/<stage>/DONE              written last: the stage finished

A stage is built in ``RUN/.<stage>.partial`` and renamed into place only once ``DONE`` is written,
so a stage killed half-way leaves only a partial folder, which the next attempt discards and redoes
from the start. A finished stage is skipped when its fingerprint (its config plus the fingerprints of
the stages it reads) matches, refused with a clear message when it does not, and, with
``overwrite=True``, moved aside to ``RUN/.replaced/`` rather than deleted.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from lerp.errors import LerpError
from lerp.io import _json_default, read_json, write_json

MARKER = "DONE"


def fingerprint(obj: Any) -> str:
    """A short stable hash of a JSON-serialisable object."""
    text = json.dumps(obj, sort_keys=True, default=_json_default)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class RunFolder:
    """A run's root folder, bound to one task and seed."""

    def __init__(self, root: str | os.PathLike[str], task: str, seed: int) -> None:
        self.root = Path(root)
        self.task = task
        self.seed = seed
        meta = self.root / "run.json"
        if meta.exists():
            info = read_json(meta)
            if not isinstance(info, dict) or "task" not in info:
                raise LerpError(f"{self.root} is not a lerp run folder (run.json has no task)")
            if info["task"] != task:
                raise LerpError(f"run folder {self.root} was made for {info['task']}, not {task}; "
                                "use another --out")
            if int(info.get("seed", seed)) != seed:
                raise LerpError(f"run folder {self.root} was made for seed {info['seed']}, not {seed}; "
                                "use another --out")
        else:
            foreign = self.root.exists() and any(not p.name.startswith(".") for p in self.root.iterdir())
            if foreign and not any((self.root / s / MARKER).exists() for s in _known_stage_dirs(self.root)):
                raise LerpError(f"{self.root} exists and is not a lerp run folder; use another --out")
            self.root.mkdir(parents=True, exist_ok=True)
            write_json(meta, {"task": task, "seed": seed, "created": time.strftime("%Y-%m-%dT%H:%M:%S")})

    def stage_dir(self, name: str) -> Path:
        return self.root / name

    def is_done(self, name: str) -> bool:
        return (self.root / name / MARKER).exists()

    def require(self, name: str) -> Path:
        """The folder of a finished stage, or a clear error telling which command makes it."""
        if not self.is_done(name):
            raise LerpError(f"stage {name!r} has not finished in {self.root}; run `lerp {name}` "
                            f"(or `lerp run`) first")
        return self.root / name

    def stage_fingerprint(self, name: str) -> str:
        return str(read_json(self.require(name) / "config.json")["fingerprint"])

    def record(self, name: str, config: dict[str, Any], inputs: list[str]) -> dict[str, Any]:
        """The config record of a stage, with its fingerprint."""
        record: dict[str, Any] = {"stage": name, "task": self.task, "seed": self.seed, "config": config,
                                  "inputs": {s: self.stage_fingerprint(s) for s in inputs}}
        record["fingerprint"] = fingerprint(record)
        return record

    @contextmanager
    def stage(self, name: str, config: dict[str, Any], inputs: list[str],
              overwrite: bool = False) -> Iterator[Path | None]:
        """Run a stage: yields a fresh partial folder to fill, or ``None`` if the stage is already done.

        ``inputs`` names the stages read; their fingerprints enter this stage's fingerprint, so a stage
        built on changed inputs counts as changed too.
        """
        record = self.record(name, config, inputs)
        final = self.root / name
        if (final / MARKER).exists() and self.check_unchanged(name, config, inputs, overwrite):
            yield None
            return
        partial = self.root / f".{name}.partial"
        if partial.exists():
            shutil.rmtree(partial)
        partial.mkdir(parents=True)
        write_json(partial / "config.json", record)
        start = time.time()
        yield partial
        write_json(partial / MARKER, {"seconds": round(time.time() - start, 2),
                                      "finished": time.strftime("%Y-%m-%dT%H:%M:%S")})
        if final.exists():
            backup = self.root / ".replaced" / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"
            backup.parent.mkdir(exist_ok=True)
            os.replace(final, backup)
        os.replace(partial, final)

    def check_unchanged(self, name: str, config: dict[str, Any], inputs: list[str], overwrite: bool = False) -> bool:
        """Whether the finished stage ``name`` has this config's fingerprint; if it has not, a
        :class:`LerpError` naming what changed (or ``False`` with ``overwrite``)."""
        record = self.record(name, config, inputs)
        old = read_json(self.root / name / "config.json")
        if old.get("fingerprint") == record["fingerprint"]:
            return True
        if overwrite:
            return False
        raise LerpError(f"stage {name!r} in {self.root} was made with a different config "
                        f"({_diff(old, record)}); pass --overwrite to redo it (the old one is kept in "
                        f"{self.root / '.replaced'})")

    def seconds(self, name: str) -> float | None:
        marker = self.root / name / MARKER
        return float(read_json(marker)["seconds"]) if marker.exists() else None


def _known_stage_dirs(root: Path) -> list[str]:
    return [p.name for p in root.iterdir() if p.is_dir()]


def _diff(old: dict[str, Any], new: dict[str, Any]) -> str:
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


def copy_finished_stage(src_root: Path, dst: RunFolder, name: str, expected_fingerprint: str) -> bool:
    """Copy a finished stage from another run folder (``--reuse``) if it has the same fingerprint."""
    src = Path(src_root) / name
    if dst.is_done(name) or not (src / MARKER).exists():
        return False
    if read_json(src / "config.json").get("fingerprint") != expected_fingerprint:
        return False
    partial = dst.root / f".{name}.partial"
    if partial.exists():
        shutil.rmtree(partial)
    shutil.copytree(src, partial)
    os.replace(partial, dst.root / name)
    return True
