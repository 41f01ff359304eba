"""Small networks and their on-disk form: ``<name>.safetensors`` (tensors) + ``<name>.json`` (the rest).

No pickle anywhere: tensors go through safetensors, everything else is JSON.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

from lerp.errors import LerpError


def mlp(n_in: int, hidden: Sequence[int], n_out: int, activation: type[nn.Module] = nn.ReLU) -> nn.Sequential:
    """A plain MLP: Linear -> activation for each hidden size, then a linear head."""
    layers: list[nn.Module] = []
    last = n_in
    for h in hidden:
        layers += [nn.Linear(last, h), activation()]
        last = h
    layers.append(nn.Linear(last, n_out))
    return nn.Sequential(*layers)


def save_module(folder: Path, name: str, state: dict[str, torch.Tensor], meta: dict[str, Any]) -> None:
    """Save a ``state_dict`` and its JSON description (``meta`` must say how to rebuild the module)."""
    folder.mkdir(parents=True, exist_ok=True)
    save_file({k: v.detach().cpu().contiguous().clone() for k, v in state.items()},
              str(folder / f"{name}.safetensors"))
    (folder / f"{name}.json").write_text(json.dumps(meta, indent=2) + "\n")


def load_module(folder: Path, name: str, kind: str) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """Load what :func:`save_module` wrote, checking that ``meta["kind"] == kind``."""
    folder = Path(folder)
    meta_path, tensor_path = folder / f"{name}.json", folder / f"{name}.safetensors"
    if not meta_path.exists() or not tensor_path.exists():
        raise LerpError(f"{folder} holds no saved {kind} ({meta_path.name} and {tensor_path.name} needed)")
    try:
        meta = json.loads(meta_path.read_text())
    except json.JSONDecodeError:
        raise LerpError(f"{meta_path} is not valid JSON") from None
    if meta.get("kind") != kind:
        raise LerpError(f"{meta_path} describes a {meta.get('kind')!r}, not a {kind!r}")
    try:
        state = load_file(str(tensor_path))
    except (SafetensorError, OSError, ValueError) as exc:
        raise LerpError(f"{tensor_path} is not a readable safetensors file ({exc})") from None
    return state, meta
