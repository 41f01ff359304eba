"""Collecting episodes with a batched policy, and the noise-injected rollouts of eq. (10)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from lerp.data.frames import ObsBuffer
from lerp.data.trajectories import Trajectory
from lerp.envs import family_of, get_task, make_batch, make_env, task_spaces
from lerp.envs.base import Games
from lerp.errors import LerpError
from lerp.policies import HeldNoise, Policy, noisy_act
from lerp.progress import progress

_POOL: dict[str, list[Any]] = {}
_GAMES: dict[tuple[str, int], Games] = {}


def _borrow(task: str, n: int) -> list[Any]:
    """``n`` environments of ``task``, made once per process and reused by every later call: making one costs
    a MuJoCo model compile (about 4 ms) or an Atari ROM load (about 0.1 s), and the learning curve and the
    demonstrator's checkpoints collect a few episodes many times. Every episode resets its environment with
    its own seed, so which environment ran what before changes nothing (tested)."""
    pool = _POOL.setdefault(task, [])
    while len(pool) < n:
        pool.append(make_env(task))
    return pool[:n]


def collect(task: str, policy: Policy, episodes: int, seed: int, max_steps: int = 1000,
            eta: float | Sequence[float] = float("nan"), batch: int = 16, bar: Any | None = None,
            noise: bool = False, hold: int = 1) -> list[Trajectory]:
    """Run ``episodes`` episodes, ``batch`` environments at a time, the policy acting on all at once.

    ``eta`` labels the episodes (one value, or one per episode); with ``noise=True`` it is also applied:
    each action is replaced with probability eta by a uniform one (eq. 10, :func:`~lerp.policies.noisy_act`),
    so episodes of many noise levels share one batch; ``hold`` > 1 holds each uniform action that many steps
    (:class:`~lerp.policies.HeldNoise`, not the paper's noise). Episode ``i`` resets its environment with seed
    ``seed + i`` and all randomness comes from ``np.random.default_rng(seed)``: the result is a function of
    the arguments. The environments are stepped as one :class:`~lerp.envs.batch.EnvBatch` (with the family's
    lean step where it has one: the same numbers as the environments' own step). On a family with a C++
    vector environment (Atari) the episodes run there instead (:func:`_collect_games`: the same game frame for
    frame under the same actions; episodes are then a function of the arguments with ``batch`` among them).
    Frame stacks are kept as their frames
    (:class:`~lerp.data.frames.ObsBuffer`): a trajectory's ``obs`` is then a read-only view of them.
    """
    rng = np.random.default_rng(seed)
    etas = np.broadcast_to(np.asarray(eta, dtype=np.float64), (episodes,))
    act_space = task_spaces(task)[1]
    held = HeldNoise(hold, episodes) if noise and hold != 1 else None
    if family_of(task).make_games is not None and episodes > 0:
        return _collect_games(task, policy, episodes, seed, max_steps, etas, min(batch, episodes), bar, noise,
                              rng, held)
    out: list[Trajectory] = []
    envs = make_batch(task, _borrow(task, min(batch, episodes)))
    for start in range(0, episodes, envs.num):
        n = min(envs.num, episodes - start)
        obs = [ObsBuffer(envs.reset(k, seed=seed + start + k)) for k in range(n)]
        acts: list[list[np.ndarray]] = [[] for _ in range(n)]
        rews: list[list[float]] = [[] for _ in range(n)]
        terminated = [False] * n
        progress_x = [0.0] * n
        live = list(range(n))
        while live:
            batch_obs = np.stack([obs[k].last for k in live])
            if batch_obs.dtype != np.uint8:
                batch_obs = batch_obs.astype(np.float32)
            if noise:
                ids = start + np.asarray(live)
                batch_acts = noisy_act(policy, batch_obs, etas[ids], act_space, rng, held, ids)
            else:
                batch_acts = policy.act(batch_obs, rng)
            still = []
            o, r, term, trunc, prog = envs.step(live, batch_acts)
            for j, (k, a) in enumerate(zip(live, batch_acts, strict=True)):
                obs[k].append(o[j])
                acts[k].append(a)
                rews[k].append(float(r[j]))
                progress_x[k] = float(prog[j])
                if term[j]:
                    terminated[k] = True
                if not (term[j] or trunc[j] or len(acts[k]) >= max_steps):
                    still.append(k)
            if bar is not None:
                bar.update(len(live))
            live = still
        for k in range(n):
            o_arr = obs[k].array()
            out.append(Trajectory(obs=o_arr if o_arr.dtype == np.uint8 else o_arr.astype(np.float32),
                                  acts=np.asarray(acts[k]), rews=np.asarray(rews[k]), terminated=terminated[k],
                                  eta=float(etas[start + k]), progress=progress_x[k]))
    return out


def _collect_games(task: str, policy: Policy, episodes: int, seed: int, max_steps: int, etas: np.ndarray,
                   slots: int, bar: Any | None, noise: bool, rng: np.random.Generator,
                   held: HeldNoise | None = None) -> list[Trajectory]:
    """:func:`collect` on a family's C++ vector environment (:attr:`~lerp.envs.base.TaskFamily.make_games`):
    ``slots`` games stepped together, slot k seeded with ``seed + k``, each slot starting the next episode as
    soon as its own ends (episodes numbered in the order they start), the policy acting on the live slots at
    once. The result is a function of the arguments (``batch`` included: it sets the slots)."""
    key = (task, slots)
    if key not in _GAMES:
        make_games = family_of(task).make_games
        assert make_games is not None
        _GAMES[key] = make_games(get_task(task), slots)
    games = _GAMES[key]
    act_space = task_spaces(task)[1]
    out: list[Trajectory | None] = [None] * episodes
    running = [-1] * slots  # the episode each slot plays, -1 when idle
    obs: dict[int, ObsBuffer] = {}
    acts: dict[int, list[np.ndarray]] = {}
    rews: dict[int, list[float]] = {}
    current = games.start(seed)  # every slot's latest stack
    for k in range(slots):
        running[k] = k
        obs[k], acts[k], rews[k] = ObsBuffer(current[k], sliding=True), [], []
    next_episode = slots
    idle = np.zeros(slots, dtype=np.int64)
    while any(i >= 0 for i in running):
        live = [k for k in range(slots) if running[k] >= 0]
        eps = np.asarray([running[k] for k in live])
        stacks = current if len(live) == slots else current[live]
        batch_acts = (noisy_act(policy, stacks, etas[eps], act_space, rng, held, eps) if noise
                      else policy.act(stacks, rng))
        full = idle.copy()
        full[live] = batch_acts
        o, r, term, trunc, prog = games.step(full)
        current = o.copy()
        for k, i, a in zip(live, eps, batch_acts, strict=True):
            obs[i].append(o[k])
            acts[i].append(a)
            rews[i].append(float(r[k]))
            if term[k] or trunc[k] or len(acts[i]) >= max_steps:
                o_arr = obs.pop(i).array()
                out[i] = Trajectory(obs=o_arr, acts=np.asarray(acts.pop(i)), rews=np.asarray(rews.pop(i)),
                                    terminated=bool(term[k]), eta=float(etas[i]), progress=float(prog[k]))
                running[k] = -1
                if next_episode < episodes:
                    running[k] = next_episode
                    current[k] = games.reset(k)
                    obs[next_episode] = ObsBuffer(current[k], sliding=True)
                    acts[next_episode], rews[next_episode] = [], []
                    next_episode += 1
        if bar is not None:
            bar.update(len(live))
    return [t for t in out if t is not None]


def noise_rollouts(task: str, base: Policy, noise_levels: Sequence[float], episodes_per_level: int,
                   seed: int, max_steps: int = 1000, desc: str = "rollouts", batch: int = 100,
                   hold: int = 1) -> list[Trajectory]:
    """Eq. (10) at every noise level: ``episodes_per_level`` episodes of pi_eta, labelled with eta (``hold``:
    each uniform action held that many steps, :class:`~lerp.policies.HeldNoise`; 1 is eq. (10)).

    All levels run in one batch of environments, so the policy network is called once per time step
    for up to ``batch`` episodes.
    """
    for eta in noise_levels:
        if not 0.0 <= eta <= 1.0:
            raise LerpError(f"noise level eta={eta} is outside [0, 1]")
    etas = [float(eta) for eta in noise_levels for _ in range(episodes_per_level)]
    with progress(len(etas) * max_steps, desc) as bar:
        return collect(task, base, len(etas), seed, max_steps, eta=etas, batch=batch, bar=bar, noise=True,
                       hold=hold)


def noise_curve(trajs: Sequence[Trajectory]) -> list[dict[str, float]]:
    """Mean return and length per noise level (the 'return vs noise' plot)."""
    levels = sorted({t.eta for t in trajs})
    rows = []
    for eta in levels:
        sel = [t for t in trajs if t.eta == eta]
        rows.append({"eta": eta, "mean_return": float(np.mean([t.ret for t in sel])),
                     "std_return": float(np.std([t.ret for t in sel])),
                     "mean_length": float(np.mean([len(t) for t in sel])),
                     "mean_progress": float(np.mean([t.progress for t in sel])), "episodes": len(sel)})
    return rows
