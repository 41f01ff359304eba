"""Minari datasets in and out: demonstrations imported from one, a run's episodes exported as some.

In: ``lerp demos --minari DATASET`` (the pipeline's ``demos_file`` ``"minari:DATASET"``, :func:`source`) reads
the episodes of a dataset in the local Minari store (``MINARI_DATASETS_PATH``, else ``~/.minari/datasets``) or
at a path, and checks them with every check of an imported ``.npz``
(:func:`lerp.data.trajectories.from_arrays`: spaces, lengths, finiteness), each problem one
:class:`~lerp.errors.LerpError`. Nothing is downloaded: ``minari download ID`` brings a published dataset into
the store first.

Out: :func:`export` writes trajectories as a Minari dataset (HDF5, images stored losslessly), each episode's noise
level eta (and progress) in its episode metadata and, for tools that read only the steps, in ``infos["eta"]`` at
every step; :func:`lerp.pipeline.export.export_run` (``lerp export RUN --minari``) writes a run's demonstrations
and noise rollouts so.

Minari (``pip install 'lerp[minari]'``) is imported only when a dataset is read or written.
"""

from __future__ import annotations

import hashlib
import os
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from lerp.data import trajectories as tj
from lerp.errors import LerpError

PREFIX = "minari:"
"""What marks a Minari dataset among the pipeline's demonstration sources (``RunOptions.demos_file``)."""


def _minari() -> Any:
    try:
        import minari
    except ImportError:
        raise LerpError("Minari datasets need minari: pip install 'lerp[minari]'") from None
    return minari


def source(dataset: str) -> str:
    """The demonstration source (``demos_file``) of a Minari dataset id or path."""
    return PREFIX + dataset


def is_source(demos_file: str | os.PathLike[str]) -> bool:
    """Whether a demonstration source names a Minari dataset (:func:`source`)."""
    return str(demos_file).startswith(PREFIX)


def _name(dataset: str) -> str:
    return dataset[len(PREFIX):] if is_source(dataset) else dataset


def store() -> Path:
    """The local Minari store: ``MINARI_DATASETS_PATH``, else ``~/.minari/datasets``."""
    env = os.environ.get("MINARI_DATASETS_PATH")
    return (Path(env) if env else Path.home() / ".minari" / "datasets").resolve()


def data_path(dataset: str) -> Path:
    """The ``data`` folder of a dataset given by id (in the local store) or by path (the dataset's folder or its
    ``data`` folder); a :class:`LerpError` naming what to do when there is none. Never downloads."""
    name = _name(dataset)
    if not name:
        raise LerpError("give a Minari dataset id (e.g. mujoco/hopper/medium-v0) or a dataset folder")
    given = Path(name).expanduser()
    for candidate in (given / "data", given):
        if (candidate / "metadata.json").is_file():
            return candidate.resolve()
    if given.exists():
        raise LerpError(f"{given} is not a Minari dataset (no metadata.json in it or in its data/ folder)")
    _minari()
    from minari.dataset.minari_dataset import parse_dataset_id

    try:
        parse_dataset_id(name)
    except ValueError:
        raise LerpError(f"{name!r} is neither a folder nor a Minari dataset id "
                        "((namespace/)name-vN, e.g. mujoco/hopper/medium-v0)") from None
    found = store() / name / "data"
    if not (found / "metadata.json").is_file():
        raise LerpError(f"no Minari dataset {name} in the local store ({store()}); with network access, "
                        f"`minari download {name}` brings it (lerp never downloads)")
    return found


def open_dataset(dataset: str) -> Any:
    """The :class:`minari.MinariDataset` of an id or path (:func:`data_path`)."""
    minari = _minari()
    path = data_path(dataset)
    try:
        return minari.MinariDataset(path)
    except (ValueError, KeyError, OSError, AssertionError) as exc:
        raise LerpError(f"cannot read the Minari dataset at {path} ({type(exc).__name__}: {exc})") from None


def _label(dataset: str) -> str:
    return f"Minari dataset {_name(dataset)}"


def _check_space(label: str, what: str, given: gym.Space[Any], task: gym.Space[Any] | None) -> None:
    if not isinstance(given, spaces.Box | spaces.Discrete):
        raise LerpError(f"{label}: its {what} space is {given}; lerp's tasks take Box or Discrete {what}s")
    if task is not None and isinstance(given, spaces.Discrete) != isinstance(task, spaces.Discrete):
        raise LerpError(f"{label}: its {what} space is {given}, the task's is {task}")


def _stored(a: np.ndarray) -> np.ndarray:
    """As a trajectory file stores an array: uint8 images as they are, integers int64, the rest float32."""
    a = np.asarray(a)
    if a.dtype == np.uint8 or a.dtype == np.bool_:
        return a
    return a.astype(np.int64) if np.issubdtype(a.dtype, np.integer) else a.astype(np.float32)


def load(dataset: str, obs_space: gym.Space[Any] | None = None,
         act_space: gym.Space[Any] | None = None) -> list[tj.Trajectory]:
    """The episodes of a Minari dataset as trajectories, checked as an imported ``.npz`` is (and against the task's
    spaces). Rewards are the dataset's (they only report the demonstrations' return); an episode ends
    ``terminated`` when its last step is a termination; eta and progress are read from the episode metadata where
    :func:`export` wrote them, else NaN."""
    ds = open_dataset(dataset)
    label = _label(dataset)
    _check_space(label, "observation", ds.observation_space, obs_space)
    _check_space(label, "action", ds.action_space, act_space)
    episodes = list(ds.iterate_episodes())
    if not episodes:
        raise LerpError(f"{label} holds no episodes")
    obs, acts, rews, lengths, terminated = [], [], [], [], []
    for ep in episodes:
        o, a = ep.observations, ep.actions
        if not isinstance(o, np.ndarray) or not isinstance(a, np.ndarray):
            raise LerpError(f"{label}: episode {ep.id} holds {type(o).__name__} observations and "
                            f"{type(a).__name__} actions; lerp reads arrays")
        t = len(a)
        if len(o) != t + 1 or len(ep.rewards) != t:
            raise LerpError(f"{label}: episode {ep.id} has {len(o)} observations, {t} actions and "
                            f"{len(ep.rewards)} rewards (need T + 1, T and T)")
        obs.append(_stored(o))
        acts.append(_stored(a))
        rews.append(np.asarray(ep.rewards, dtype=np.float64))
        lengths.append(t)
        terminated.append(bool(t and np.asarray(ep.terminations)[-1]))
    meta = list(ds.storage.get_episode_metadata(ds.episode_indices))
    if any(len(o.shape) != len(obs[0].shape) or o.shape[1:] != obs[0].shape[1:] for o in obs):
        raise LerpError(f"{label}: its episodes' observations differ in shape")
    if any(a.shape[1:] != acts[0].shape[1:] for a in acts):
        raise LerpError(f"{label}: its episodes' actions differ in shape")
    arrays = {"obs": np.concatenate(obs), "acts": np.concatenate(acts), "rews": np.concatenate(rews),
              "lengths": np.array(lengths, dtype=np.int64), "terminated": np.array(terminated, dtype=bool),
              "eta": np.array([float(m.get("eta", np.nan)) for m in meta], dtype=np.float64),
              "progress": np.array([float(m.get("progress", np.nan)) for m in meta], dtype=np.float64)}
    return tj.from_arrays(arrays, label, obs_space, act_space)


def record(dataset: str) -> dict[str, Any]:
    """What enters the demos stage's fingerprint for a Minari dataset: its name and a digest of its files (so a
    changed dataset is a changed stage, as a changed ``.npz`` is)."""
    path = data_path(dataset)
    digest = hashlib.sha256()
    for f in sorted(p for p in path.rglob("*") if p.is_file()):
        digest.update(f.relative_to(path).as_posix().encode())
        with open(f, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                digest.update(block)
    return {"source": "minari", "dataset": _name(dataset), "sha256": digest.hexdigest()[:16]}


@contextmanager
def _store_at(root: Path | None) -> Iterator[None]:
    """Minari's functions on the store at ``root`` (its ``MINARI_DATASETS_PATH``) for the duration."""
    if root is None:
        yield
        return
    before = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root.resolve())  # Minari joins a relative store's paths twice
    try:
        yield
    finally:
        if before is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = before


def _env_spec(task: str) -> Any:
    """The gymnasium spec a dataset of ``task`` can recover its environment from (``recover_environment``), where
    the registered environment's observations are the task's (not Atari, whose stacks are lerp's preprocessing)."""
    from lerp.envs import family_of

    if family_of(task).image_observations:
        return None
    try:
        return gym.spec(task)
    except gym.error.Error:
        return None


def export(trajs: Sequence[tj.Trajectory], dataset_id: str, task: str, description: str,
           root: str | Path | None = None, overwrite: bool = False) -> Path:
    """Write trajectories of ``task`` as the Minari dataset ``dataset_id`` (in ``root``, a store folder, or the
    local store) and return its folder. Observations ``obs`` [T + 1], actions, true rewards (NaN where unknown),
    terminations at the last step of an episode the task ended, truncations at the last step of the others;
    episode metadata ``eta`` and ``progress``, and ``infos["eta"]`` at every step. ``overwrite`` replaces a dataset
    of that id; otherwise one is refused."""
    minari = _minari()
    from minari.data_collector.episode_buffer import EpisodeBuffer
    from minari.dataset.minari_dataset import parse_dataset_id

    from lerp.envs import task_spaces

    try:
        parse_dataset_id(dataset_id)
    except ValueError:
        raise LerpError(f"{dataset_id!r} is not a Minari dataset id ((namespace/)name-vN)") from None
    if not trajs:
        raise LerpError(f"no episodes to write as {dataset_id}")
    obs_space, act_space = task_spaces(task)
    buffers = []
    for t in trajs:
        last = np.zeros(len(t), dtype=bool)
        last[-1] = True
        buffers.append(EpisodeBuffer(
            observations=np.asarray(t.obs), actions=np.asarray(t.acts),
            rewards=np.asarray(t.rews, dtype=np.float64), terminations=last & t.terminated,
            truncations=last & (not t.terminated), infos={"eta": np.full(len(t) + 1, t.eta, dtype=np.float64)}))
    with _store_at(Path(root) if root is not None else None):
        target = store() / dataset_id
        if (target / "data").exists():
            if not overwrite:
                raise LerpError(f"a Minari dataset {dataset_id} exists in {store()}; give another id or overwrite it")
            minari.delete_dataset(dataset_id)
        with warnings.catch_warnings():  # author, permalink, ...: Minari's reminders for published datasets
            warnings.simplefilter("ignore")
            ds = minari.create_dataset_from_buffers(
                dataset_id, buffers, env=_env_spec(task), observation_space=obs_space, action_space=act_space,
                algorithm_name="lerp", description=description, data_format="hdf5", jpeg_encoding=False)
        ds.storage.update_episode_metadata([{"eta": float(t.eta), "progress": float(t.progress),
                                             "terminated": bool(t.terminated)} for t in trajs],
                                           range(len(trajs)))
    return target


__all__ = ["PREFIX", "data_path", "export", "is_source", "load", "open_dataset", "record", "source", "store"]
