"""Files written safely: strict JSON and ``.npz`` written atomically (temp file + rename), never pickled; what a
marker vouches for fsynced before it (:func:`sync_tree`)."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sys
from pathlib import Path
from typing import Any

from lerp.errors import LerpError


def _tmp(path: Path, suffix: str = ".tmp") -> Path:
    """A temp name beside ``path`` of this process's own, so two processes never write one temp file."""
    return path.with_name(f"{path.name}.{os.getpid()}{suffix}")


def write_json(path: Path, obj: Any, durable: bool = False) -> None:
    """Write strict JSON (NaN and infinity become null) atomically (temp file + rename); ``durable``: on disk
    before this returns (the file and its folder fsynced), for a marker that says something else is kept."""
    text = json.dumps(_finite(obj), indent=2, default=_json_default, allow_nan=False) + "\n"
    tmp = _tmp(path)
    with open(tmp, "w") as f:
        f.write(text)
        if durable:
            f.flush()
            _fsync(f.fileno())
    os.replace(tmp, path)
    if durable:
        sync_dir(path.parent)


def save_npz(path: Path, arrays: dict[str, Any]) -> None:
    """Write a compressed ``.npz`` atomically (temp file + rename); never pickles."""
    import numpy as np

    tmp = _tmp(path, ".tmp.npz")
    np.savez_compressed(tmp, allow_pickle=False, **arrays)  # type: ignore[arg-type]
    os.replace(tmp, path)


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _fsync(fd: int) -> None:
    """fsync, and on macOS F_FULLFSYNC as well: its fsync leaves the data in the drive's cache."""
    os.fsync(fd)
    if sys.platform == "darwin":
        import fcntl

        with contextlib.suppress(OSError):  # a file system without it (some network ones): fsync is what there is
            fcntl.fcntl(fd, fcntl.F_FULLFSYNC)


def sync_dir(path: Path) -> None:
    """fsync a folder (or a file), so the renames and new names in it survive a power loss (F_FULLFSYNC too on
    macOS)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        _fsync(fd)
    finally:
        os.close(fd)


def sync_tree(root: Path) -> None:
    """fsync every file below ``root``, then its folders from the deepest up: what a marker written next
    vouches for is on disk first (a rename alone is committed before the data it names)."""
    folders = [root]
    for p in sorted(root.rglob("*")):
        if p.is_dir():
            folders.append(p)
        elif p.is_file():
            sync_dir(p)
    for folder in sorted(folders, key=lambda f: len(f.parts), reverse=True):
        sync_dir(folder)


def _finite(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, float | np.floating):
        return float(obj) if np.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _finite(obj.tolist())
    return obj


def _json_default(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise LerpError(f"missing file {path}") from None
    except json.JSONDecodeError as exc:
        raise LerpError(f"{path} is not valid JSON ({exc.msg} at line {exc.lineno})") from None


