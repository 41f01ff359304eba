"""Does a HalfCheetah reward pay for standing still? Per run: the learned return (as PPO sees the reward) of three
zero-action episodes (the cheetah stays upright where it starts) against the demonstrations' learned return,
and the learner's own (three stochastic episodes of the saved policy, where the run has one) beside its true
return and forward progress. A lever that ranks a do-nothing policy below the noise levels would only help where
stillness is paid for.

    python results/still_check.py runs/hcepl/HalfCheetah-v5-lerp-? ...
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
from hc_extrapolation import returns  # type: ignore[import-not-found]

from lerp.config import from_dict
from lerp.data import trajectories as tj
from lerp.data.rollouts import collect
from lerp.envs import task_spaces
from lerp.policies import PPOPolicy
from lerp.rewards.model import RewardModel

TASK = "HalfCheetah-v5"


class Zero:
    """The do-nothing policy: zero torque on every joint."""

    def __init__(self, act_dim: int) -> None:
        self.act_dim = act_dim

    def act(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return np.zeros((len(obs), self.act_dim), np.float32)


def learned(model: RewardModel, cfg: Any, trajs: list[tj.Trajectory]) -> float:
    """The mean learned return of ``trajs``, the reward as PPO saw it."""
    return float(np.mean(returns(model, cfg, trajs, "as PPO saw it")))


def main() -> None:
    spaces = task_spaces(TASK)
    still = collect(TASK, Zero(spaces[1].shape[0]), 3, seed=123)
    print(f"zero-action episodes: true return {[round(t.ret, 1) for t in still]}, "
          f"progress {[round(t.progress, 2) for t in still]} m\n")
    print("| run | learner (return, m) | demonstrations: learned / true return | zero action: learned return | "
          "learner's episodes: learned / true return, m |")
    print("|---|---|---|---|---|")
    for folder in map(Path, sys.argv[1:]):
        cfg = from_dict(json.loads((folder / "config.json").read_text()))
        demos = tj.load(folder / "demos" / "demos.npz", *spaces)
        model = RewardModel.load(folder / "reward")  # "as PPO saw it" leaves the model as it is
        learned_demos, learned_still = learned(model, cfg, demos), learned(model, cfg, still)
        report = folder / "report.json"
        rl = json.loads(report.read_text())["rl"] if report.exists() else {}
        learner = f"{rl['mean']:.0f}, {rl['mean_progress']:.1f}" if rl else "(running)"
        own = "-"
        if (folder / "rl" / "DONE").exists():
            eps = collect(TASK, PPOPolicy.load(folder / "rl", deterministic=False), 3, seed=321)
            own = (f"{learned(model, cfg, eps):.0f} / {np.mean([t.ret for t in eps]):.0f}, "
                   f"{np.mean([t.progress for t in eps]):.1f}")
        print(f"| {folder.parent.name}/{folder.name} | {learner} | {learned_demos:.0f} / "
              f"{np.mean([t.ret for t in demos]):.0f} | {learned_still:.0f} | {own} |", flush=True)


if __name__ == "__main__":
    main()
