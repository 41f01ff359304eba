"""Where in the noise rankings is a HalfCheetah learner's posture? Per run: the learner's mean posture (pitch and
the six joint angles, standardised as the reward's inputs; two stochastic episodes of the saved policy) and, for
each noise level of the run's rollouts, the share of states within a distance of 1 of it (the same seven
standardised coordinates), their true return and the mean |z| of the joint velocities. A learner that stalls in a
posture that BC holds at eta 0 copies the top of its ranking.

    python results/stall_pose.py runs/hcepl/HalfCheetah-v5-lerp-2 ...
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from lerp.data import trajectories as tj
from lerp.data.rollouts import collect
from lerp.envs import task_spaces
from lerp.policies import PPOPolicy
from lerp.rewards.model import RewardModel

TASK = "HalfCheetah-v5"
POSTURE = slice(1, 8)  # the root's pitch and the six joint angles of HalfCheetah-v5's observation
JOINT_VELOCITIES = slice(11, 17)
LEVELS = (0.0, 0.05, 0.1, 0.2, 0.5, 0.95)


def learner_pose(folder: Path) -> tuple[np.ndarray, np.ndarray, list[tj.Trajectory], np.ndarray]:
    """The reward's input mean and std, two stochastic episodes of the run's saved learner, and its mean posture
    in those standardised coordinates."""
    model = RewardModel.load(folder / "reward")
    mean, std = model.in_mean.numpy(), model.in_std.numpy()
    episodes = collect(TASK, PPOPolicy.load(folder / "rl", deterministic=False), 2, seed=321)
    return mean, std, episodes, np.concatenate([(t.obs - mean) / std for t in episodes])[:, POSTURE].mean(0)


def level_cell(trajs: list[tj.Trajectory], mean: np.ndarray, std: np.ndarray, pose: np.ndarray) -> str:
    """One level's cell: the share of states within distance 1 of ``pose``, the mean true return and the mean
    |z| of the joint velocities."""
    if not trajs:
        return "-"
    z = np.concatenate([(t.obs - mean) / std for t in trajs])
    near = float((np.linalg.norm(z[:, POSTURE] - pose, axis=1) < 1.0).mean())
    return f"{near:.2f} / {np.mean([t.ret for t in trajs]):.0f} / {np.abs(z[:, JOINT_VELOCITIES]).mean():.2f}"


def main() -> None:
    spaces = task_spaces(TASK)
    print("| run | learner: true return, m, joint-velocity abs(z) | "
          + " | ".join(f"eta {e:g}: near / return / vel" for e in LEVELS) + " |")
    print("|---|---|" + "---|" * len(LEVELS))
    for folder in map(Path, sys.argv[1:]):
        mean, std, episodes, pose = learner_pose(folder)
        z_learner = np.concatenate([(t.obs - mean) / std for t in episodes])
        by_eta: dict[float, list[tj.Trajectory]] = {}
        for t in tj.load(folder / "rollouts" / "rollouts.npz", *spaces):
            by_eta.setdefault(round(float(t.eta), 3), []).append(t)
        cells = [level_cell(by_eta.get(eta, []), mean, std, pose) for eta in LEVELS]
        print(f"| {folder.parent.name}/{folder.name} | {np.mean([t.ret for t in episodes]):.0f}, "
              f"{np.mean([t.progress for t in episodes]):.1f}, {np.abs(z_learner[:, JOINT_VELOCITIES]).mean():.2f} | "
              + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
