"""Networks chosen from the observation space, and their on-disk form.

As Stable-Baselines3 picks ``MlpPolicy`` or ``CnnPolicy`` from the observation space, :func:`body_for`
and :func:`sb3_policy_for` pick the network of BC, the reward model and PPO: an MLP for vector
observations, a CNN for image stacks (uint8 [C, 84, 84], as the Atari family's): the Nature-DQN CNN for
BC, the D-REX reference's smaller CNN for the reward (:mod:`lerp.nets.cnn`). Saved networks are
``<name>.safetensors`` (tensors) + ``<name>.json`` (how to rebuild them); no pickle anywhere.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

from lerp.errors import LerpError
from lerp.io import writing
from lerp.nets.cnn import CNNS


def mlp(n_in: int, hidden: Sequence[int], n_out: int, activation: type[nn.Module] = nn.ReLU) -> nn.Sequential:
    """A plain MLP: Linear -> activation for each hidden size, then a linear head."""
    layers: list[nn.Module] = []
    last = n_in
    for h in hidden:
        layers += [nn.Linear(last, h), activation()]
        last = h
    layers.append(nn.Linear(last, n_out))
    return nn.Sequential(*layers)


def is_image(space: gym.Space[Any]) -> bool:
    """Image stacks (uint8, 3-D), as SB3's ``is_image_space`` decides for CnnPolicy."""
    return isinstance(space, gym.spaces.Box) and len(space.shape) == 3 and space.dtype == "uint8"


def body_for(obs_space: gym.Space[Any], n_extra: int, hidden: Sequence[int], n_out: int,
             cnn: str = "nature") -> nn.Module:
    """The network for ``obs_space`` (plus ``n_extra`` flat input features, e.g. actions) -> ``n_out``.

    Vectors: an MLP with ``hidden``. Image stacks: the CNN named ``cnn`` (``lerp.nets.cnn.CNNS``), which
    reads inputs already scaled to [0, 1] and takes no extra features."""
    if is_image(obs_space):
        if n_extra:
            raise LerpError("image observations cannot be combined with action features (use_actions)")
        if cnn not in CNNS:
            raise LerpError(f"unknown CNN {cnn!r}; choose one of {', '.join(CNNS)}")
        shape = tuple(obs_space.shape or ())
        return CNNS[cnn](int(shape[0]), n_out)
    if not isinstance(obs_space, gym.spaces.Box) or len(obs_space.shape) != 1:
        raise LerpError(f"observation space {obs_space} is not supported (a flat Box)")
    return mlp(int(obs_space.shape[0]) + n_extra, hidden, n_out)


def sb3_policy_for(obs_space: gym.Space[Any]) -> Any:
    """SB3's policy for the observation space: ``CnnPolicy`` on images, else SB3's MLP actor-critic with a
    leaner rollout forward pass (:class:`~lerp.nets.actor_critic.MlpActorCritic`, the same numbers)."""
    if is_image(obs_space):
        return "CnnPolicy"
    from lerp.nets.actor_critic import MlpActorCritic

    return MlpActorCritic


def unique_tensors(state: dict[str, torch.Tensor]) -> tuple[dict[str, torch.Tensor], dict[str, str]]:
    """A ``state_dict``'s tensors once each, as CPU copies, and the keys that name a tensor already among them
    (``{alias: key}``). SB3's CNN policy holds its shared CNN under three names (``features_extractor``,
    ``pi_features_extractor``, ``vf_features_extractor``), which safetensors would otherwise store three times
    (20 MB a checkpoint instead of 6.7 MB)."""
    tensors: dict[str, torch.Tensor] = {}
    aliases: dict[str, str] = {}
    seen: dict[tuple[Any, ...], str] = {}
    for key, value in state.items():
        t = value.detach()
        ident = (t.device, t.untyped_storage().data_ptr(), t.storage_offset(), tuple(t.shape), t.stride(), t.dtype)
        if t.numel() and ident in seen:
            aliases[key] = seen[ident]
            continue
        seen[ident] = key
        tensors[key] = t.cpu().contiguous().clone()
    return tensors, aliases


def with_aliases(tensors: dict[str, torch.Tensor], aliases: dict[str, str]) -> dict[str, torch.Tensor]:
    """The ``state_dict`` that :func:`unique_tensors` took apart: every alias given its tensor again."""
    return {**tensors, **{alias: tensors[key] for alias, key in aliases.items()}}


def save_module(folder: Path, name: str, state: dict[str, torch.Tensor], meta: dict[str, Any]) -> None:
    """Save a ``state_dict`` and its JSON description (``meta`` must say how to rebuild the module); a tensor held
    under several names is stored once (:func:`unique_tensors`; ``meta["aliases"]``)."""
    folder.mkdir(parents=True, exist_ok=True)
    tensors, aliases = unique_tensors(state)
    if aliases:
        meta = {**meta, "aliases": aliases}
    with writing(folder / f"{name}.safetensors"):  # a failure (a full disk) as an OSError naming the file
        save_file(tensors, str(folder / f"{name}.safetensors"))
    with writing(folder / f"{name}.json"):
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
    try:
        state = with_aliases(state, meta.get("aliases", {}))
    except KeyError as exc:
        raise LerpError(f"{meta_path} names {exc} as an alias, which {tensor_path.name} does not hold") from None
    return state, meta


def resolve_precision(precision: str, device: str | torch.device = "cpu") -> str:
    """``auto`` -> bfloat16 where ``device`` does bfloat16 matmuls natively (a CPU: oneDNN's check; a CUDA device:
    torch's), else float32."""
    if precision != "auto":
        return precision
    if torch.device(device).type == "cuda":
        return "bfloat16" if torch.cuda.is_bf16_supported() else "float32"
    try:
        native = bool(torch.backends.mkldnn.is_available() and torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        native = False
    return "bfloat16" if native else "float32"
