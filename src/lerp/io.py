"""Files written safely: strict JSON, ``.npz``, text and figures written atomically (temp file + rename), never
pickled; what a marker vouches for fsynced before it (:func:`sync_tree`).

A write that fails (a full disk, a read-only folder) leaves no temp file behind and raises an :class:`OSError`
naming the file, which the command line turns into one ``lerp: error:`` line; :func:`writing` makes one of a
safetensors write failure too (its ``SafetensorError`` is no OSError).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from lerp.errors import LerpError


def _tmp(path: Path, suffix: str = ".tmp") -> Path:
    """A temp name beside ``path`` of this process's own, so two processes never write one temp file."""
    return path.with_name(f"{path.name}.{os.getpid()}{suffix}")


def as_os_error(exc: BaseException, path: str | os.PathLike[str] | None = None) -> OSError | None:
    """``exc`` as the :class:`OSError` of a failed write: itself, or the one a safetensors write failure reports in
    its message (``... No space left on device (os error 28)``) with ``path`` as its file; None for anything else."""
    if isinstance(exc, OSError):
        return exc
    if type(exc).__name__ == "SafetensorError":
        found = re.search(r"os error (\d+)|code: (\d+)", str(exc))
        if found:
            code = int(found.group(1) or found.group(2))
            return OSError(code, os.strerror(code), None if path is None else os.fspath(path))
    return None


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(OSError):
            path.unlink()


@contextlib.contextmanager
def writing(path: str | os.PathLike[str], *leftovers: Path) -> Iterator[None]:
    """Write ``path`` in the ``with`` block: if that fails, ``leftovers`` (temp files or folders) are removed, and the
    failure is raised as an :class:`OSError` naming ``path`` (a safetensors write failure as the one it reports, an
    OSError of a write that names no file with ``path``)."""
    try:
        yield
    except BaseException as exc:
        for p in leftovers:
            _remove(p)
        mapped = as_os_error(exc, path)
        if mapped is not None and mapped.filename is None and mapped.errno is not None:
            mapped = OSError(mapped.errno, mapped.strerror, os.fspath(path))  # the errno's own subclass
        if mapped is None or mapped is exc:
            raise
        raise mapped from None


@contextlib.contextmanager
def atomic(path: Path, suffix: str = ".tmp") -> Iterator[Path]:
    """A temp path beside ``path`` to write in the ``with`` block, renamed to ``path`` once the block is done; removed
    if the block fails (``suffix`` ends the temp name: writers that pick a format by extension need it)."""
    tmp = _tmp(path, suffix)
    with writing(path, tmp):
        yield tmp
        os.replace(tmp, path)


def write_json(path: Path, obj: Any, durable: bool = False) -> None:
    """Write strict JSON (NaN and infinity become null) atomically (temp file + rename); ``durable``: on disk
    before this returns (the file and its folder fsynced), for a marker that says something else is kept."""
    text = json.dumps(_finite(obj), indent=2, default=_json_default, allow_nan=False) + "\n"
    with atomic(path) as tmp, open(tmp, "w") as f:
        f.write(text)
        if durable:
            f.flush()
            _fsync(f.fileno())
    if durable:
        sync_dir(path.parent)


def write_text(path: Path, text: str) -> None:
    """Write a text file atomically (temp file + rename)."""
    with atomic(path) as tmp:
        tmp.write_text(text)


def save_figure(fig: Any, path: Path, dpi: int = 100) -> None:
    """Save a matplotlib figure atomically (temp file + rename), in the format of ``path``'s extension."""
    with atomic(path, f".tmp{path.suffix}") as tmp:
        fig.savefig(tmp, dpi=dpi)


def save_npz(path: Path, arrays: dict[str, Any]) -> None:
    """Write a compressed ``.npz`` atomically (temp file + rename); never pickles."""
    import numpy as np

    with atomic(path, ".tmp.npz") as tmp:
        np.savez_compressed(tmp, allow_pickle=False, **arrays)  # type: ignore[arg-type]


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
        raise LerpError(f"{path} is not valid JSON ({exc.msg}: line {exc.lineno})") from None
    except UnicodeDecodeError:
        raise LerpError(f"{path} is not valid JSON (not UTF-8 text)") from None


