"""Would the ensemble's disagreement see an exploit? Per run: the learner's policy (``rl/``) played again on a
few starts, and for its states and the demonstrations' the per-step mean and spread (std across members) of
the members' rewards as PPO saw them (each member normalised as the run's ``--reward-norm`` says), the
spread also relative to the mean's per-step std on the demonstrations. Nothing is retrained.

    python results/flip_disagreement.py runs/hc9m/HalfCheetah-v5-drex-0 ... [--episodes 2] > OUT.md
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from lerp.config import from_dict
from lerp.data import trajectories as tj
from lerp.data.rollouts import collect
from lerp.envs import task_spaces
from lerp.policies import PPOPolicy
from lerp.rewards.model import RewardModel
from lerp.rewards.normalizers import get_normalizer


def members(model: RewardModel, norm_name: str, trajs: list[tj.Trajectory]) -> np.ndarray:
    norm = get_normalizer(norm_name, model)
    return np.concatenate([norm(model.predict_members_traj(t), False) for t in trajs], axis=1)  # [M, steps]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--episodes", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(1)
    print("| run | learner's true return, progress | demos: mean reward / step, members' std | learner: mean reward / "
          "step, members' std | learner's std / demos' std |")
    print("|---|---|---|---|---|")
    for folder in map(Path, args.runs):
        cfg = from_dict(json.loads((folder / "config.json").read_text()))
        spaces = task_spaces(cfg.task)
        model = RewardModel.load(folder / "reward")
        demos = tj.load(folder / "demos" / "demos.npz", *spaces)
        learner = collect(cfg.task, PPOPolicy.load(folder / "rl", deterministic=False), args.episodes, seed=30_000,
                          max_steps=cfg.eval.max_steps)
        d, l_ = members(model, cfg.rl.reward_norm, demos), members(model, cfg.rl.reward_norm, learner)
        ds, ls = d.std(0).mean(), l_.std(0).mean()
        print(f"| {folder.name} | {np.mean([t.ret for t in learner]):.0f}, "
              f"{np.mean([t.progress for t in learner]):.1f} m | {d.mean():.3f}, {ds:.3f} | {l_.mean():.3f}, "
              f"{ls:.3f} | {ls / ds:.2f} |", flush=True)


if __name__ == "__main__":
    main()
