"""Trajectory records and their ``.npz`` format.

A :class:`Trajectory` is frozen: ``obs`` holds T+1 observations (the last is the one after the final
action), ``acts`` and ``rews`` hold T entries. Observations are [T+1, *obs_shape] (float32 vectors, or
uint8 images as they come), actions [T, *act_shape] (float32 for a Box, int64 [T] for a Discrete space).
A set of trajectories is stored flat in one ``.npz``:

========================  ===================  ============================================
key                       shape                meaning
========================  ===================  ============================================
``obs``                   [sum(T_i + 1), ...]  observations, episode after episode
``frames``, ``stack``     [sum(T_i + K), H, W] instead of ``obs`` for frame stacks [K, H, W] (Atari):
                          []                   each episode's frames once (``lerp.data.frames``)
``acts``                  [sum(T_i), ...]      actions
``rews``                  [sum(T_i)]           ground-truth rewards (optional for user demos)
``lengths``               [E]                  T_i, the number of actions of each episode
``terminated``            [E]                  episode ended by the task (not by the time limit)
``eta``                   [E]                  noise level that produced it (optional)
``progress``              [E]                  the task family's progress measure (optional; MuJoCo:
                                               torso x displacement; read from ``x_progress`` in
                                               version-1 files)
``meta``                  []                   JSON string: format, version, task, ...
========================  ===================  ============================================

A ``.json`` file with the same metadata and per-episode summaries is written beside it. Version 3 added
``frames``/``stack``; files of versions 1-2 read as before.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from lerp.data.frames import stack, unstack
from lerp.errors import LerpError
from lerp.io import save_npz, write_json

FORMAT = "lerp.trajectories"
VERSION = 3


@dataclass(frozen=True)
class Trajectory:
    """One episode: ``obs`` [T+1, ...], ``acts`` [T, ...], ``rews`` [T] (NaN when unknown); ``progress`` is
    the task family's progress measure at the end of the episode."""

    obs: np.ndarray
    acts: np.ndarray
    rews: np.ndarray
    terminated: bool = False
    eta: float = float("nan")
    progress: float = float("nan")
    info: dict[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        t = len(self.acts)
        if self.obs.ndim < 2 or self.acts.ndim < 1 or self.rews.shape != (t,) or len(self.obs) != t + 1:
            raise LerpError(f"inconsistent trajectory shapes: obs {self.obs.shape}, acts {self.acts.shape}, "
                            f"rews {self.rews.shape} (need obs [T+1, ...], acts [T, ...], rews [T])")

    def __len__(self) -> int:
        return len(self.acts)

    @property
    def ret(self) -> float:
        """Undiscounted ground-truth return (NaN when rewards are unknown)."""
        return float(np.sum(self.rews))


def save(path: str | Path, trajs: Sequence[Trajectory], meta: dict[str, Any]) -> None:
    """Write trajectories to ``path`` (.npz) and a ``.json`` summary beside it."""
    path = Path(path)
    if not trajs:
        raise LerpError("refusing to save an empty trajectory set")
    meta = {"format": FORMAT, "version": VERSION, **meta}
    frames = [f for f in (unstack(t.obs) for t in trajs) if f is not None]
    if len(frames) == len(trajs):  # frame stacks: each frame once
        observations = {"frames": np.concatenate(frames), "stack": np.array(trajs[0].obs.shape[1], dtype=np.int64)}
    else:
        observations = {"obs": _as_stored(np.concatenate([t.obs for t in trajs]))}
    arrays = {
        **observations,
        "acts": _as_stored(np.concatenate([t.acts for t in trajs])),
        "rews": np.concatenate([t.rews for t in trajs]).astype(np.float64),
        "lengths": np.array([len(t) for t in trajs], dtype=np.int64),
        "terminated": np.array([t.terminated for t in trajs], dtype=bool),
        "eta": np.array([t.eta for t in trajs], dtype=np.float64),
        "progress": np.array([t.progress for t in trajs], dtype=np.float64),
        "meta": np.array(json.dumps(meta)),
    }
    save_npz(path, arrays)
    summary = {**meta, "episodes": len(trajs),
               "returns": [t.ret for t in trajs], "lengths": [len(t) for t in trajs],
               "eta": [t.eta for t in trajs], "progress": [t.progress for t in trajs]}
    write_json(path.with_suffix(".json"), summary)


def _as_stored(a: np.ndarray) -> np.ndarray:
    if a.dtype == np.uint8:
        return a
    return a.astype(np.int64) if np.issubdtype(a.dtype, np.integer) else a.astype(np.float32)


def load(path: str | Path, obs_space: gym.Space[Any] | None = None,
         act_space: gym.Space[Any] | None = None) -> list[Trajectory]:
    """Read a trajectory ``.npz``, checking it is well formed (and fits ``obs_space``/``act_space``).

    Files written by other tools are accepted when they carry ``obs``, ``acts`` and ``lengths``
    in the layout above; every problem is reported as one :class:`LerpError`.
    """
    path = Path(path)
    if not path.exists():
        raise LerpError(f"no such file: {path}")
    return from_arrays(read_npz(path), str(path), obs_space, act_space)


def from_arrays(arrays: dict[str, np.ndarray], path: str, obs_space: gym.Space[Any] | None = None,
                act_space: gym.Space[Any] | None = None) -> list[Trajectory]:
    """Trajectories from the arrays of a trajectory file (the table above), with every check of :func:`load`;
    ``path`` names their source in the errors (an importer of another format builds the arrays and calls this)."""
    stack_k = int(arrays["stack"]) if "frames" in arrays and "stack" in arrays else 0
    missing = [k for k in ("obs", "acts", "lengths") if k not in arrays and not (k == "obs" and stack_k)]
    if missing:
        raise LerpError(f"{path} is not a trajectory file: missing array(s) {', '.join(missing)} "
                        "(need obs [sum(T+1), D], acts [sum(T), A], lengths [E])")
    acts, lengths = arrays["acts"], arrays["lengths"].astype(np.int64)
    if lengths.ndim != 1 or len(lengths) == 0:
        raise LerpError(f"{path} holds no episodes (lengths has shape {lengths.shape})")
    if (lengths < 1).any():
        raise LerpError(f"{path}: every episode needs at least one action")
    n_eps, n_acts = len(lengths), int(lengths.sum())
    if stack_k:
        frames = arrays["frames"]
        if frames.ndim != 3 or stack_k < 1 or len(frames) != n_acts + n_eps * stack_k:
            raise LerpError(f"{path}: frames {frames.shape} do not hold {n_eps} episodes of {n_acts} actions "
                            f"in stacks of {stack_k} (need {n_acts + n_eps * stack_k} frames [H, W])")
        starts = np.concatenate([[0], np.cumsum(lengths + stack_k)])
        episode_obs = [stack(frames[starts[i]:starts[i + 1]], stack_k) for i in range(n_eps)]
        obs = episode_obs[0]  # for the shape checks below
    else:
        obs = arrays["obs"]
    if obs.ndim < 2 or acts.ndim < 1:
        raise LerpError(f"{path}: obs must be [N, ...] and acts [N, ...], got {obs.shape} and {acts.shape}")
    if len(acts) != n_acts or (not stack_k and len(obs) != n_acts + n_eps):
        raise LerpError(f"{path}: lengths sum to {n_acts} actions over {n_eps} episodes, so obs needs "
                        f"{n_acts + n_eps} rows and acts {n_acts}; got {len(obs)} and {len(acts)}")
    if not ((obs.dtype == np.uint8 or np.isfinite(obs).all()) and np.isfinite(acts).all()):
        raise LerpError(f"{path}: observations or actions contain NaN or infinity")
    if obs_space is not None and obs.shape[1:] != obs_space.shape:
        shape = tuple(obs_space.shape or ())
        what = f"{obs.shape[1]} features" if obs.ndim == 2 else f"shape {obs.shape[1:]}"
        want = f"{shape[0]}" if len(shape) == 1 else f"shape {shape}"
        raise LerpError(f"{path}: observations have {what}, the task has {want}")
    if act_space is not None:
        _check_actions(path, acts, act_space)
    rews = arrays.get("rews", np.full(n_acts, np.nan))
    if rews.shape != (n_acts,):
        raise LerpError(f"{path}: rews has shape {rews.shape}, expected ({n_acts},)")
    per_ep = {k: arrays.get(k, np.full(n_eps, default)) for k, default in
              (("terminated", False), ("eta", np.nan), ("progress", np.nan))}
    if "progress" not in arrays and "x_progress" in arrays:  # version-1 files
        per_ep["progress"] = arrays["x_progress"]
    for k, v in per_ep.items():
        if v.shape != (n_eps,):
            raise LerpError(f"{path}: {k} has shape {v.shape}, expected ({n_eps},)")
    out, o, a = [], 0, 0
    for i, t in enumerate(lengths):
        out.append(Trajectory(obs=episode_obs[i] if stack_k else obs[o:o + t + 1], acts=acts[a:a + t],
                              rews=rews[a:a + t],
                              terminated=bool(per_ep["terminated"][i]), eta=float(per_ep["eta"][i]),
                              progress=float(per_ep["progress"][i])))
        o += t + 1
        a += t
    return out


def _check_actions(path: str, acts: np.ndarray, space: gym.Space[Any]) -> None:
    if isinstance(space, spaces.Discrete):
        ok = acts.ndim == 1 and np.all(acts == np.round(acts))
        if not ok:
            raise LerpError(f"{path}: actions must be integers of shape [N] for the task's {space}, "
                            f"got shape {acts.shape}")
        if acts.min() < space.start or acts.max() >= space.start + space.n:
            raise LerpError(f"{path}: actions lie outside the task's {space} "
                            f"(from {acts.min():g} to {acts.max():g})")
        return
    assert isinstance(space, spaces.Box)
    if acts.shape[1:] != space.shape:
        raise LerpError(f"{path}: actions have {acts.shape[1] if acts.ndim == 2 else acts.shape[1:]} dimensions, "
                        f"the task has {space.shape[0] if len(space.shape) == 1 else space.shape}")
    tol = 1e-4 * np.maximum(1.0, np.abs(space.high - space.low))
    if (acts < space.low - tol).any() or (acts > space.high + tol).any():
        raise LerpError(f"{path}: actions lie outside the task's bounds [{space.low.min():g}, {space.high.max():g}] "
                        f"(from {acts.min():g} to {acts.max():g})")


def read_npz(path: str | Path) -> dict[str, np.ndarray]:
    """All arrays of an ``.npz``, never unpickling; a file that is not one is a :class:`LerpError`."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            magic = f.read(4)
    except OSError as exc:
        raise LerpError(f"cannot read {path} ({exc.strerror})") from None
    if magic != b"PK\x03\x04":  # every .npz is a zip archive; np.load would take anything else for a pickle
        raise LerpError(f"{path} is not a readable .npz file (not a zip archive)")
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except ValueError as exc:
        if "pickle" in str(exc).lower():
            raise LerpError(f"{path} holds pickled (object) arrays, which lerp never loads") from None
        raise LerpError(f"{path} is not a readable .npz file ({exc})") from None
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        raise LerpError(f"{path} is not a readable .npz file ({type(exc).__name__}: {exc})") from None


def read_meta(path: str | Path) -> dict[str, Any]:
    """The metadata stored in a trajectory file (empty for foreign files)."""
    arrays = read_npz(path)
    return dict(json.loads(str(arrays["meta"]))) if "meta" in arrays else {}


def summary(trajs: Sequence[Trajectory]) -> dict[str, Any]:
    """Mean/std/best return, mean length and forward progress of a set of trajectories."""
    rets = np.array([t.ret for t in trajs])
    return {"returns": rets.tolist(), "mean": float(rets.mean()), "std": float(rets.std()),
            "best": float(rets.max()), "mean_length": float(np.mean([len(t) for t in trajs])),
            "mean_progress": float(np.nanmean([t.progress for t in trajs]))
            if any(np.isfinite(t.progress) for t in trajs) else float("nan"), "episodes": len(trajs)}
