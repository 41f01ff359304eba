"""Do a HalfCheetah reward's members disagree where its learner goes? Per run: the members' normalised outputs per
step (no control penalty), their mean and their spread (the std across members, averaged over steps) on the
demonstrations and on three stochastic episodes of the saved learner, and the ratio of the two spreads. A
penalty on the spread (``--ensemble-penalty``) can only hold a learner back where the ratio is large.

    python results/member_disagreement.py runs/hcepl/HalfCheetah-v5-lerp-? ...
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from lerp.config import from_dict
from lerp.data import trajectories as tj
from lerp.data.rollouts import collect
from lerp.data.trajectories import Trajectory
from lerp.envs import task_spaces
from lerp.policies import PPOPolicy
from lerp.rewards.model import RewardModel
from lerp.rewards.normalizers import LearnedReward

TASK = "HalfCheetah-v5"


def members(reward: LearnedReward, trajs: list[Trajectory]) -> tuple[float, float]:
    """The members' mean output per step and their spread (std across members), averaged over all steps."""
    out = np.concatenate([reward.normalizer(reward.frozen(np.asarray(t.obs[1:], np.float32)), False)
                          for t in trajs], axis=1)
    return float(out.mean()), float(out.std(0).mean())


def main() -> None:
    spaces = task_spaces(TASK)
    print("| run | learner: true return, m | demonstrations: members' mean / spread | learner: mean / spread | "
          "spread ratio |")
    print("|---|---|---|---|---|")
    for folder in map(Path, sys.argv[1:]):
        cfg = from_dict(json.loads((folder / "config.json").read_text()))
        reward = LearnedReward(RewardModel.load(folder / "reward"), cfg.rl.reward_norm, 0.0, spaces[1])
        demos = tj.load(folder / "demos" / "demos.npz", *spaces)
        episodes = collect(TASK, PPOPolicy.load(folder / "rl", deterministic=False), 3, seed=321)
        (dm, ds), (lm, ls) = members(reward, demos), members(reward, episodes)
        print(f"| {folder.parent.name}/{folder.name} | {np.mean([t.ret for t in episodes]):.0f}, "
              f"{np.mean([t.progress for t in episodes]):.1f} | {dm:.3f} / {ds:.3f} | {lm:.3f} / {ls:.3f} | "
              f"{ls / ds:.2f} |", flush=True)


if __name__ == "__main__":
    main()
