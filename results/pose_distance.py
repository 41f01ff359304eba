"""How far is a collapsed HalfCheetah learner's posture from its run's training rollouts? Per run: the learner's
mean posture (pitch and six joint angles, raw and standardised as the reward's inputs; results/stall_pose.py's
two episodes) and the distance of every training-rollout state to it in the standardised coordinates (minimum,
1%, 10% and 50% quantiles).

    python results/pose_distance.py runs/hcepl/HalfCheetah-v5-lerp-2 runs/hcbcsel2/HalfCheetah-v5-lerp-{2,1}
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from stall_pose import POSTURE, TASK, learner_pose  # type: ignore[import-not-found]

from lerp.data import trajectories as tj
from lerp.envs import task_spaces


def main() -> None:
    print("| run | posture, raw (pitch, 6 joints, rad) | posture, z | distance: min / 1% / 10% / 50% |")
    print("|---|---|---|---|")
    for folder in map(Path, sys.argv[1:]):
        mean, std, episodes, pose = learner_pose(folder)
        raw = np.concatenate([t.obs for t in episodes])[:, POSTURE].mean(0)
        rollouts = tj.load(folder / "rollouts" / "rollouts.npz", *task_spaces(TASK))
        z = np.concatenate([(t.obs - mean) / std for t in rollouts])[:, POSTURE]
        d = np.linalg.norm(z - pose, axis=1)
        q = np.quantile(d, [0.01, 0.1, 0.5])
        print(f"| {folder.parent.name}/{folder.name} | {', '.join(f'{x:.2f}' for x in raw)} | "
              f"{', '.join(f'{x:.2f}' for x in pose)} | {d.min():.2f} / {q[0]:.2f} / {q[1]:.2f} / {q[2]:.2f} |",
              flush=True)


if __name__ == "__main__":
    main()
