"""Snapshots of a PPO run in progress, so that a long RL stage killed mid-way goes on from where it was.

A run folder resumes at stage granularity (a finished stage is kept, an unfinished one is redone); the
learner's stage is the one that can run for hours (10M steps at the paper preset: about 75 minutes of
MuJoCo on one core here, 11-13 hours of Atari), and the demonstrator's PPO as long at Atari's paper preset.
:class:`Snapshots` saves, between two rollouts (after an update, before the next collection), everything PPO
needs to go on: the policy's and Adam's tensors (safetensors), the step and update counts, VecNormalize's
statistics and a learned reward's running ones (``.npz``), the learning curve and the recent training episodes
(JSON), and the state of the callbacks it keeps (:class:`Kept`: the demonstrator's checkpoints, their list,
evaluations and freeze, in ``state.json``, their files under the snapshot; an adversarial method's discriminator,
its weights, Adam's state and its batches' random stream; GIRIL's CVAE). The snapshot lives beside the stage
(``RUN/.rl.snapshot``, ``RUN/.demonstrator.snapshot``: outside the partial folder that an interrupted stage
loses), is replaced atomically (fsynced first), carries its files' checksums, is used only by a stage with the
same fingerprint on inputs that hold what they held when it was written (not rebuilt since) and whose files check
out, and is deleted once the finished stage is on disk (or when a stage it was built on is rebuilt).

A resumed learner (or demonstrator) is not the run that was not interrupted, bit for bit: its environments start
new episodes at the snapshot and its random streams are drawn afresh from there (seeded from the run's seed and the
number of resumes, so a resumed run is still a function of its seed and of where it was interrupted); what it made
before the snapshot (the curve's points, the demonstrator's checkpoints) is kept as it was. The stage records its
resumes in ``resumed.json``, each with the seconds its earlier attempts had trained to the snapshot
(``seconds_before``), which the stage's time in its marker includes.
"""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, Protocol, TypeGuard

import numpy as np
import torch
from safetensors import safe_open
from safetensors.torch import load_file, save_file
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecNormalize

from lerp.errors import LerpError
from lerp.io import read_json, save_npz, sha256_file, sync_dir, sync_tree, write_json, writing
from lerp.nets import unique_tensors, with_aliases
from lerp.stack import stack_versions

FORMAT = 1
FILES = ("weights.safetensors", "stats.npz")
_RMS = ("mean", "var", "count")


class Kept(Protocol):
    """A callback that a snapshot keeps beside PPO, under the name :attr:`kept_as`: its :meth:`state` (JSON), its
    :meth:`tensors` (what changes as it trains: saved whole in every snapshot) and the files in its :attr:`folder`
    (written once and never changed: linked into every snapshot). :meth:`restore` goes on from them. Kept so:
    the demonstrator's checkpoints (:class:`lerp.algorithms.ppo.Checkpoints`), an adversarial method's
    discriminator (:class:`lerp.algorithms.adversarial.DiscriminatorUpdates`), a fixed network such as GIRIL's CVAE
    (:class:`KeptModule`)."""

    kept_as: str
    folder: Path | None

    def state(self) -> dict[str, Any]: ...

    def tensors(self) -> dict[str, torch.Tensor]: ...

    def restore(self, state: dict[str, Any], tensors: dict[str, torch.Tensor]) -> None: ...


def is_kept(callback: object) -> TypeGuard[Kept]:
    """Whether a snapshot keeps ``callback`` (it names itself with ``kept_as``: :class:`Kept`)."""
    return isinstance(getattr(callback, "kept_as", None), str)


class KeptModule(BaseCallback):
    """A network trained before PPO and fixed while it trains (GIRIL's CVAE), kept in every snapshot with ``state``
    (JSON: its training history), so that a stage going on from a snapshot goes on with that network rather than one
    trained again (:func:`peek` finds it before the stage would train it)."""

    folder = None

    def __init__(self, kept_as: str, module: torch.nn.Module, state: dict[str, Any] | None = None) -> None:
        super().__init__()
        self.kept_as, self.module, self._state = kept_as, module, dict(state or {})

    def state(self) -> dict[str, Any]:
        return self._state

    def tensors(self) -> dict[str, torch.Tensor]:
        return {k: v.detach().cpu().contiguous().clone() for k, v in self.module.state_dict().items()}

    def restore(self, state: dict[str, Any], tensors: dict[str, torch.Tensor]) -> None:
        self.module.load_state_dict(tensors)
        self._state = dict(state)

    def _on_step(self) -> bool:
        return True


def optimizer_tensors(optimizer: torch.optim.Optimizer, prefix: str = "optim") -> tuple[dict[str, torch.Tensor],
                                                                                        list[dict[str, Any]]]:
    """An optimizer's state as tensors named ``{prefix}.{index}.{name}`` (CPU copies) and its param groups (JSON)."""
    optim = optimizer.state_dict()
    tensors = {f"{prefix}.{index}.{name}": torch.as_tensor(value).detach().cpu().contiguous().clone()
               for index, state in optim["state"].items() for name, value in state.items()}
    return tensors, optim["param_groups"]


def load_optimizer(optimizer: torch.optim.Optimizer, tensors: dict[str, torch.Tensor], param_groups: list[Any],
                   prefix: str = "optim") -> None:
    """Put :func:`optimizer_tensors`' state back into a freshly built ``optimizer`` of the same parameters."""
    state: dict[int, dict[str, torch.Tensor]] = {}
    for key, value in tensors.items():
        if key.startswith(prefix + "."):
            _, index, name = key.split(".", 2)
            state.setdefault(int(index), {})[name] = value
    groups = [{k: tuple(v) if isinstance(v, list) and k != "params" else v for k, v in group.items()}
              for group in param_groups]  # JSON gave Adam's betas back as a list
    optimizer.load_state_dict({"state": state, "param_groups": groups})
    for group in optimizer.param_groups:  # how it computes is the model's, not the snapshot's (same numbers)
        for how in ("foreach", "fused"):
            if how in optimizer.defaults:
                group[how] = optimizer.defaults[how]


def _running(venv: VecNormalize) -> list[tuple[str, Any]]:
    """The running statistics a learner carries: VecNormalize's and those of the learned reward's normaliser
    (``running``: one per member), by name."""
    named: list[tuple[str, Any]] = [("obs", venv.obs_rms if venv.norm_obs else None), ("ret", venv.ret_rms)]
    reward = getattr(venv.venv, "reward", None)
    named += [(f"reward{m}", rms) for m, rms in enumerate(getattr(getattr(reward, "normalizer", None), "rms", []))]
    return [(name, rms) for name, rms in named if rms is not None]


def _stats(venv: VecNormalize) -> dict[str, np.ndarray]:
    return {f"{name}_{field}": np.asarray(getattr(rms, field), dtype=np.float64)
            for name, rms in _running(venv) for field in _RMS}


def _set_stats(venv: VecNormalize, arrays: dict[str, np.ndarray]) -> None:
    for name, rms in _running(venv):
        rms.mean = arrays[f"{name}_mean"].copy()
        rms.var = arrays[f"{name}_var"].copy()
        rms.count = float(arrays[f"{name}_count"])


def _beside(folder: Path, suffix: str) -> Path:
    """The snapshot being written (``.tmp``) or the one being replaced (``.old``)."""
    return folder.with_name(folder.name + suffix)


def discard(folder: Path) -> None:
    """Remove the snapshot in ``folder`` and what a write of it may have left beside it."""
    for path in (folder, _beside(folder, ".tmp"), _beside(folder, ".old")):
        shutil.rmtree(path, ignore_errors=True)


def _keep_files(src: Path, dst: Path) -> list[str]:
    """Put the files below ``src`` under ``dst`` (hard links: they are written once and never changed; copies where
    the file system has no links); their paths relative to ``dst.parent``."""
    kept = []
    dst.mkdir(parents=True)
    for path in sorted(src.rglob("*")) if src.is_dir() else []:
        target = dst / path.relative_to(src)
        if path.is_dir():
            target.mkdir(parents=True, exist_ok=True)
        elif path.is_file():
            try:
                os.link(path, target)
            except OSError:  # no hard links here; a full disk fails the copy too, and so the write
                shutil.copy2(path, target)
            kept.append(target.relative_to(dst.parent).as_posix())
    return kept


def save(folder: Path, model: Any, venv: VecNormalize, fingerprint: str, progress: dict[str, Any],
         resumed: list[dict[str, Any]], inputs: dict[str, str] | None = None,
         kept: Mapping[str, Kept] | None = None, digests: dict[str, str] | None = None,
         record: dict[str, Any] | None = None, seconds: float | None = None) -> None:
    """Write a snapshot of ``model`` (an SB3 PPO) to ``folder``, replacing the one there atomically; with ``kept``,
    each callback's state (``state.json``'s ``kept``) and its folder's files (under the snapshot, by name).
    ``digests``: the checksums of kept files known already (by path in the snapshot; filled in here), so that
    a file kept by every snapshot is read once, not at every one. ``record``: the config record of the stage
    (whose fingerprint is ``fingerprint``), kept in ``state.json`` so that a later run of other settings can say
    which of them differ (:func:`lerp.pipeline.runs.snapshot_change`). ``seconds``: how long the stage has trained
    to here, over every attempt (``state.json``'s ``seconds``)."""
    tmp, old = _beside(folder, ".tmp"), _beside(folder, ".old")
    shutil.rmtree(tmp, ignore_errors=True)
    digests = digests if digests is not None else {}
    with writing(folder, tmp):  # a failed write (a full disk) leaves the last good snapshot and no temp folder
        tmp.mkdir(parents=True)
        files = [f for name, callback in (kept or {}).items() if callback.folder is not None
                 for f in _keep_files(callback.folder, tmp / name)]
        policy, aliases = unique_tensors(model.policy.state_dict())
        tensors = {f"policy.{k}": v for k, v in policy.items()}
        optim, param_groups = optimizer_tensors(model.policy.optimizer)
        tensors.update(optim)
        for name, callback in (kept or {}).items():
            tensors.update({f"kept.{name}.{k}": v for k, v in callback.tensors().items()})
        save_file(tensors, str(tmp / "weights.safetensors"))
        save_npz(tmp / "stats.npz", _stats(venv))
        for f in files:
            if f not in digests:
                digests[f] = sha256_file(tmp / f)
        write_json(tmp / "state.json", {"format": FORMAT, "fingerprint": fingerprint, "inputs": dict(inputs or {}),
                                        "timesteps": int(model.num_timesteps), "n_updates": int(model._n_updates),
                                        **({"aliases": aliases} if aliases else {}),
                                        "param_groups": param_groups, "progress": progress,
                                        "resumed": resumed,
                                        **({"kept": {name: c.state() for name, c in kept.items()}} if kept else {}),
                                        "files": {**{f: sha256_file(tmp / f) for f in FILES},
                                                  **{f: digests[f] for f in files}},
                                        "stack": stack_versions(), **({"record": record} if record else {}),
                                        **({"seconds": round(seconds, 2)} if seconds is not None else {})})
        sync_tree(tmp)  # on disk before it replaces the last good one
    if folder.exists():
        shutil.rmtree(old, ignore_errors=True)
        os.replace(folder, old)
    os.replace(tmp, folder)
    sync_dir(folder.parent)
    shutil.rmtree(old, ignore_errors=True)


def stack_change(state: dict[str, Any]) -> dict[str, list[str]]:
    """What differs between the stack that wrote a snapshot and this one ({name: [then, now]}; empty for a
    snapshot from before stacks were kept): a learner resumed on another stack is not the same run twice over."""
    then, now = state.get("stack") or {}, stack_versions() if state.get("stack") else {}
    return {k: [then.get(k, ""), now.get(k, "")] for k in sorted(set(then) | set(now)) if then.get(k) != now.get(k)}


def find(folder: Path, fingerprint: str, inputs: dict[str, str] | None = None,
         kept: Iterable[str] = ()) -> Path | None:
    """The snapshot to resume from: ``folder`` (or what a crash between two renames left as its ``.old``) if it
    is complete (with the state of the callbacks named in ``kept``) and was made by a stage with this fingerprint on
    inputs holding ``inputs`` (a snapshot from before inputs were kept, 2026-12-18, is matched on its fingerprint
    alone), else ``None``."""
    for candidate in (folder, _beside(folder, ".old")):
        try:
            state = read_json(candidate / "state.json")
        except Exception:  # absent, or half written: not a snapshot to trust
            continue
        if (isinstance(state, dict) and state.get("format") == FORMAT and state.get("fingerprint") == fingerprint
                and all((candidate / f).exists() for f in FILES)
                and all(name in (state.get("kept") or {}) for name in kept)):
            if "inputs" in state and state["inputs"] != dict(inputs or {}):
                print(f"[lerp] snapshot {candidate}: made on inputs rebuilt since; not used", flush=True)
                continue
            if _intact(candidate, state):
                return candidate
            print(f"[lerp] snapshot {candidate}: its files do not match their checksums; not used", flush=True)
    return None


def _intact(folder: Path, state: dict[str, Any]) -> bool:
    """Whether the snapshot's files are those it was written with (a snapshot from before checksums, 2026-12-17,
    is trusted: its files load strictly or fail loudly; a zero-filled one would load, which checksums rule out)."""
    files = state.get("files")
    if files is None:
        return True
    try:  # the snapshot's own files and those it keeps for its callbacks
        return all(f in files for f in FILES) and all(sha256_file(folder / f) == digest for f, digest in files.items())
    except OSError:  # a kept file gone
        return False


def kept_tensors(folder: Path, name: str) -> dict[str, torch.Tensor]:
    """The tensors the snapshot in ``folder`` (checked by :func:`find`) keeps for the callback kept as ``name``."""
    prefix = f"kept.{name}."
    try:  # its own tensors only, not the policy's and Adam's again
        with safe_open(str(folder / "weights.safetensors"), framework="pt") as f:
            return {k[len(prefix):]: f.get_tensor(k) for k in f.keys() if k.startswith(prefix)}  # noqa: SIM118 (no __iter__)
    except Exception as exc:  # as load: say which snapshot, and how to go without it
        raise LerpError(f"the snapshot {folder} cannot be read ({exc}); delete it to start the stage afresh") from None


def peek(folder: Path, fingerprint: str, inputs: dict[str, str], name: str) -> tuple[dict[str, Any],
                                                                                     dict[str, torch.Tensor]] | None:
    """The state and tensors of the callback kept as ``name`` in the snapshot a stage will go on from (:func:`find`
    on the same arguments), or ``None`` where it will start afresh: for what a stage builds before its PPO and
    keeps in the snapshot (:class:`KeptModule`), so that it is not built again."""
    found = find(folder, fingerprint, inputs, (name,))
    if found is None:
        return None
    return read_json(found / "state.json")["kept"][name], kept_tensors(found, name)


def put_back(kept: Path, folder: Path) -> None:
    """Copy the files a snapshot keeps for a callback (``kept``, checked by :func:`find`) into its ``folder``
    (copies: the snapshot stays as it is until the next one replaces it)."""
    shutil.copytree(kept, folder, dirs_exist_ok=True)


def kept_digests(state: dict[str, Any]) -> dict[str, str]:
    """The checksums of the files a snapshot (its ``state.json``) keeps for its callbacks, by path in it."""
    return {f: digest for f, digest in (state.get("files") or {}).items() if f not in FILES}


def load(folder: Path, model: Any, venv: VecNormalize) -> dict[str, Any]:
    """Put the snapshot in ``folder`` into a freshly built ``model`` and ``venv`` (the same settings); returns
    its ``state.json`` (step count, progress, the resumes before it)."""
    state: dict[str, Any] = read_json(folder / "state.json")
    try:
        tensors = load_file(str(folder / "weights.safetensors"))
    except Exception as exc:  # SafetensorError and the like: say which snapshot, and how to go without it
        raise LerpError(f"the snapshot {folder} cannot be read ({exc}); delete it to start the stage afresh") from None
    policy = {k[len("policy."):]: v for k, v in tensors.items() if k.startswith("policy.")}
    try:
        policy = with_aliases(policy, state.get("aliases", {}))
    except KeyError as exc:
        raise LerpError(f"the snapshot {folder} names {exc} as an alias it does not hold; delete it to start the "
                        "stage afresh") from None
    model.policy.load_state_dict(policy)
    load_optimizer(model.policy.optimizer, tensors, state["param_groups"])
    with np.load(folder / "stats.npz", allow_pickle=False) as arrays:
        _set_stats(venv, {k: arrays[k] for k in arrays.files})
    model.num_timesteps = int(state["timesteps"])
    model._n_updates = int(state["n_updates"])
    return state


class Snapshots(BaseCallback):
    """Every ``every`` steps, between two rollouts, :func:`save` of the run into ``folder``; ``progress``
    gives the learning curve's state (:meth:`lerp.algorithms.ppo.Progress.state`), ``kept`` the callbacks whose
    state and files the snapshot keeps too (by name); ``digests``, the checksums of their files in the snapshot it
    goes on from; ``seconds_before``, how long the earlier attempts had trained to it (0 for a fresh run)."""

    def __init__(self, folder: Path, every: int, fingerprint: str, progress: Any,
                 resumed: list[dict[str, Any]] | None = None, inputs: dict[str, str] | None = None,
                 kept: Mapping[str, Kept] | None = None, digests: dict[str, str] | None = None,
                 record: dict[str, Any] | None = None, seconds_before: float = 0.0) -> None:
        super().__init__()
        self.seconds_before, self._started = seconds_before, time.time()
        self.folder, self.every, self.fingerprint, self.inputs = folder, every, fingerprint, dict(inputs or {})
        self.record = dict(record or {})
        self.progress, self.resumed, self.kept = progress, list(resumed or []), dict(kept or {})
        self.digests = dict(digests or {})
        self._next = 0

    def _on_training_start(self) -> None:
        self._next = self.num_timesteps + self.every
        self._started = time.time()

    def _on_rollout_start(self) -> None:
        if self.num_timesteps >= self._next:
            self._next = self.num_timesteps + self.every
            venv = self.model.get_env()
            assert isinstance(venv, VecNormalize)
            save(self.folder, self.model, venv, self.fingerprint, self.progress.state(), self.resumed, self.inputs,
                 self.kept, self.digests, self.record, self.seconds_before + time.time() - self._started)

    def _on_step(self) -> bool:
        return True
