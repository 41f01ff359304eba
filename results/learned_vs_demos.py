"""Is a failing learner exploiting its reward, or failing to optimise it? Per run: the learned return (the
reward PPO optimised: normalised, minus the control penalty) of the demonstrations against that of the
learner's last 20 training episodes, beside their true returns.

    python results/learned_vs_demos.py runs/Hopper-v5-lerp-0 sweeps/perf-old/runs/Hopper-v5-lerp-3 ...

A learner whose learned return stays below the demonstrations' has not found what its own reward pays
for (an optimisation failure); one above them with a lower true return exploits the reward.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from lerp.config import from_dict
from lerp.data import trajectories as tj
from lerp.envs import task_spaces
from lerp.pipeline.stages import ctrl_cost
from lerp.rewards.model import RewardModel
from lerp.rewards.normalizers import LearnedReward


def demos_learned(folder: Path) -> tuple[dict[str, Any], LearnedReward, list[tj.Trajectory], float]:
    """A run's config, the reward as PPO saw it, the demonstrations, and their mean learned return under it."""
    cfg = json.loads((folder / "config.json").read_text())
    obs_space, act_space = task_spaces(cfg["task"])
    reward = LearnedReward(RewardModel.load(folder / "reward"), cfg["rl"]["reward_norm"],
                           ctrl_cost(from_dict(cfg)), act_space)  # the task's penalty where rl.ctrl_cost < 0
    demos = tj.load(folder / "demos" / "demos.npz", obs_space, act_space)
    return cfg, reward, demos, float(np.mean([reward.trajectory_return(t) for t in demos]))


def main() -> None:
    print("| run | demos: learned return (true, length) | learner: learned return (true) | learner / demos (learned) |")
    print("|---|---|---|---|")
    for folder in map(Path, sys.argv[1:]):
        cfg, _, demos, d_learned = demos_learned(folder)
        episodes = json.loads((folder / "rl" / "train_episodes.json").read_text())
        d_true = float(np.mean([t.rews.sum() for t in demos]))
        l_learned = float(np.mean(episodes["learned_return_last20"]))
        l_true = float(np.mean(episodes["true_return_last20"]))
        d_len = np.mean([len(t) for t in demos])
        print(f"| {cfg['task']} {cfg['method']} seed {cfg['seed']} | {d_learned:.0f} ({d_true:.0f}, {d_len:.0f}) "
              f"| {l_learned:.0f} ({l_true:.0f}) | {l_learned / d_learned:.2f} |")


if __name__ == "__main__":
    main()
