"""Trajectory records and their ``.npz`` format.

A :class:`Trajectory` is frozen: ``obs`` holds T+1 observations (the last is the one after the final
action), ``acts`` and ``rews`` hold T entries. A set of trajectories is stored flat in one ``.npz``:

========================  ===================  ============================================
key                       shape                meaning
========================  ===================  ============================================
``obs``                   [sum(T_i + 1), D]    observations, episode after episode
``acts``                  [sum(T_i), A]        actions
``rews``                  [sum(T_i)]           ground-truth rewards (optional for user demos)
``lengths``               [E]                  T_i, the number of actions of each episode
``terminated``            [E]                  episode ended by the task (not by the time limit)
``eta``                   [E]                  noise level that produced it (optional)
``x_progress``            [E]                  torso x displacement (optional)
``meta``                  []                   JSON string: format, version, task, ...
========================  ===================  ============================================

A ``.json`` file with the same metadata and per-episode summaries is written beside it.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lerp.errors import LerpError
from lerp.runs import save_npz, write_json

FORMAT = "lerp.trajectories"
VERSION = 1


@dataclass(frozen=True)
class Trajectory:
    """One episode: ``obs`` [T+1, D], ``acts`` [T, A], ``rews`` [T] (NaN when unknown)."""

    obs: np.ndarray
    acts: np.ndarray
    rews: np.ndarray
    terminated: bool = False
    eta: float = float("nan")
    x_progress: float = float("nan")
    info: dict[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        t = len(self.acts)
        if self.obs.ndim != 2 or self.acts.ndim != 2 or self.rews.shape != (t,) or len(self.obs) != t + 1:
            raise LerpError(f"inconsistent trajectory shapes: obs {self.obs.shape}, acts {self.acts.shape}, "
                            f"rews {self.rews.shape} (need obs [T+1, D], acts [T, A], rews [T])")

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
    arrays = {
        "obs": np.concatenate([t.obs for t in trajs]).astype(np.float32),
        "acts": np.concatenate([t.acts for t in trajs]).astype(np.float32),
        "rews": np.concatenate([t.rews for t in trajs]).astype(np.float64),
        "lengths": np.array([len(t) for t in trajs], dtype=np.int64),
        "terminated": np.array([t.terminated for t in trajs], dtype=bool),
        "eta": np.array([t.eta for t in trajs], dtype=np.float64),
        "x_progress": np.array([t.x_progress for t in trajs], dtype=np.float64),
        "meta": np.array(json.dumps(meta)),
    }
    save_npz(path, arrays)
    summary = {**meta, "episodes": len(trajs),
               "returns": [t.ret for t in trajs], "lengths": [len(t) for t in trajs],
               "eta": [t.eta for t in trajs], "x_progress": [t.x_progress for t in trajs]}
    write_json(path.with_suffix(".json"), summary)


def load(path: str | Path, obs_dim: int | None = None, act_dim: int | None = None) -> list[Trajectory]:
    """Read a trajectory ``.npz``, checking it is well formed (and matches ``obs_dim``/``act_dim``).

    Files written by other tools are accepted when they carry ``obs``, ``acts`` and ``lengths``
    in the layout above; every problem is reported as one :class:`LerpError`.
    """
    path = Path(path)
    if not path.exists():
        raise LerpError(f"no such file: {path}")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise LerpError(f"{path} is not a readable .npz file ({type(exc).__name__}: {exc})") from None
    missing = [k for k in ("obs", "acts", "lengths") if k not in arrays]
    if missing:
        raise LerpError(f"{path} is not a trajectory file: missing array(s) {', '.join(missing)} "
                        "(need obs [sum(T+1), D], acts [sum(T), A], lengths [E])")
    obs, acts, lengths = arrays["obs"], arrays["acts"], arrays["lengths"].astype(np.int64)
    if lengths.ndim != 1 or len(lengths) == 0:
        raise LerpError(f"{path} holds no episodes (lengths has shape {lengths.shape})")
    if (lengths < 1).any():
        raise LerpError(f"{path}: every episode needs at least one action")
    n_eps, n_acts = len(lengths), int(lengths.sum())
    if obs.ndim != 2 or acts.ndim != 2:
        raise LerpError(f"{path}: obs and acts must be 2-D, got {obs.shape} and {acts.shape}")
    if len(acts) != n_acts or len(obs) != n_acts + n_eps:
        raise LerpError(f"{path}: lengths sum to {n_acts} actions over {n_eps} episodes, so obs needs "
                        f"{n_acts + n_eps} rows and acts {n_acts}; got {len(obs)} and {len(acts)}")
    if obs_dim is not None and obs.shape[1] != obs_dim:
        raise LerpError(f"{path}: observations have {obs.shape[1]} features, the task has {obs_dim}")
    if act_dim is not None and acts.shape[1] != act_dim:
        raise LerpError(f"{path}: actions have {acts.shape[1]} dimensions, the task has {act_dim}")
    if not (np.isfinite(obs).all() and np.isfinite(acts).all()):
        raise LerpError(f"{path}: observations or actions contain NaN or infinity")
    rews = arrays.get("rews", np.full(n_acts, np.nan))
    if rews.shape != (n_acts,):
        raise LerpError(f"{path}: rews has shape {rews.shape}, expected ({n_acts},)")
    per_ep = {k: arrays.get(k, np.full(n_eps, default)) for k, default in
              (("terminated", False), ("eta", np.nan), ("x_progress", np.nan))}
    for k, v in per_ep.items():
        if v.shape != (n_eps,):
            raise LerpError(f"{path}: {k} has shape {v.shape}, expected ({n_eps},)")
    out, o, a = [], 0, 0
    for i, t in enumerate(lengths):
        out.append(Trajectory(obs=obs[o:o + t + 1], acts=acts[a:a + t], rews=rews[a:a + t],
                              terminated=bool(per_ep["terminated"][i]), eta=float(per_ep["eta"][i]),
                              x_progress=float(per_ep["x_progress"][i])))
        o += t + 1
        a += t
    return out


def read_meta(path: str | Path) -> dict[str, Any]:
    """The metadata stored in a trajectory file (empty for foreign files)."""
    with np.load(path, allow_pickle=False) as data:
        if "meta" not in data.files:
            return {}
        return dict(json.loads(str(data["meta"])))


def summary(trajs: Sequence[Trajectory]) -> dict[str, Any]:
    """Mean/std/best return, mean length and forward progress of a set of trajectories."""
    rets = np.array([t.ret for t in trajs])
    return {"returns": rets.tolist(), "mean": float(rets.mean()), "std": float(rets.std()),
            "best": float(rets.max()), "mean_length": float(np.mean([len(t) for t in trajs])),
            "mean_progress": float(np.nanmean([t.x_progress for t in trajs]))
            if any(np.isfinite(t.x_progress) for t in trajs) else float("nan"), "episodes": len(trajs)}
