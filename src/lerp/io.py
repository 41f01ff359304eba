"""Files written safely: strict JSON and ``.npz`` written atomically (temp file + rename), never pickled."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from lerp.errors import LerpError


def write_json(path: Path, obj: Any) -> None:
    """Write strict JSON (NaN and infinity become null) atomically (temp file + rename)."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(_finite(obj), indent=2, default=_json_default, allow_nan=False) + "\n")
    os.replace(tmp, path)


def save_npz(path: Path, arrays: dict[str, Any]) -> None:
    """Write a compressed ``.npz`` atomically (temp file + rename); never pickles."""
    import numpy as np

    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(tmp, allow_pickle=False, **arrays)  # type: ignore[arg-type]
    os.replace(tmp, path)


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


