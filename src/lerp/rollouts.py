"""Collecting episodes with a batched policy, and the noise-injected rollouts of eq. (10)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from lerp.policies import NoisyPolicy, Policy
from lerp.progress import progress
from lerp.tasks import action_bounds, make_env
from lerp.trajectories import Trajectory


def collect(task: str, policy: Policy, episodes: int, seed: int, max_steps: int = 1000,
            eta: float = float("nan"), batch: int = 16, bar: Any | None = None) -> list[Trajectory]:
    """Run ``episodes`` episodes, ``batch`` environments at a time, the policy acting on all at once.

    Episode ``i`` resets its environment with seed ``seed + i`` and the policy draws from
    ``np.random.default_rng(seed)``, so the result is a function of the arguments.
    """
    rng = np.random.default_rng(seed)
    out: list[Trajectory] = []
    envs = [make_env(task) for _ in range(min(batch, episodes))]
    for start in range(0, episodes, len(envs)):
        n = min(len(envs), episodes - start)
        obs = [[envs[k].reset(seed=seed + start + k)[0]] for k in range(n)]
        acts: list[list[np.ndarray]] = [[] for _ in range(n)]
        rews: list[list[float]] = [[] for _ in range(n)]
        terminated = [False] * n
        progress_x = [0.0] * n
        live = list(range(n))
        while live:
            batch_obs = np.stack([obs[k][-1] for k in live]).astype(np.float32)
            batch_acts = policy.act(batch_obs, rng)
            still = []
            for k, a in zip(live, batch_acts, strict=True):
                o, r, term, trunc, info = envs[k].step(a)
                obs[k].append(o)
                acts[k].append(a)
                rews[k].append(float(r))
                progress_x[k] = float(info.get("x_progress", np.nan))
                if term:
                    terminated[k] = True
                if not (term or trunc or len(acts[k]) >= max_steps):
                    still.append(k)
            if bar is not None:
                bar.update(len(live))
            live = still
        for k in range(n):
            out.append(Trajectory(obs=np.asarray(obs[k], np.float32), acts=np.asarray(acts[k], np.float32),
                                  rews=np.asarray(rews[k]), terminated=terminated[k], eta=eta,
                                  x_progress=progress_x[k]))
    for env in envs:
        env.close()
    return out


def noise_rollouts(task: str, base: Policy, noise_levels: Sequence[float], episodes_per_level: int,
                   seed: int, max_steps: int = 1000, desc: str = "rollouts") -> list[Trajectory]:
    """Eq. (10) at every noise level: ``episodes_per_level`` episodes of pi_eta, labelled with eta."""
    low, high = action_bounds(task)
    out: list[Trajectory] = []
    total = len(noise_levels) * episodes_per_level * max_steps
    with progress(total, desc) as bar:
        for i, eta in enumerate(noise_levels):
            policy = NoisyPolicy(base, float(eta), low, high)
            trajs = collect(task, policy, episodes_per_level, seed=seed + 10_000 * i, max_steps=max_steps,
                            eta=float(eta), bar=bar)
            bar.set_postfix(eta=f"{eta:.2f}", ret=f"{np.mean([t.ret for t in trajs]):.0f}")
            out += trajs
    return out


def noise_curve(trajs: Sequence[Trajectory]) -> list[dict[str, float]]:
    """Mean return and length per noise level (the 'return vs noise' plot)."""
    levels = sorted({t.eta for t in trajs})
    rows = []
    for eta in levels:
        sel = [t for t in trajs if t.eta == eta]
        rows.append({"eta": eta, "mean_return": float(np.mean([t.ret for t in sel])),
                     "std_return": float(np.std([t.ret for t in sel])),
                     "mean_length": float(np.mean([len(t) for t in sel])),
                     "mean_progress": float(np.mean([t.x_progress for t in sel])), "episodes": len(sel)})
    return rows
