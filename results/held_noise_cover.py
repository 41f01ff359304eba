"""Does noise that holds each uniform action for k steps (`--noise-hold k`) put a collapsed HalfCheetah learner's
posture into the rankings? Per run and hold: BC's rollouts (3 episodes a level, seed 5) and, for each level, the
share of states within a distance of 1 of the learner's mean posture (pitch and six joint angles, standardised as
the reward's inputs; as in results/stall_pose.py), the true return and the mean |z| of the joint velocities.
No learner is trained.

    python results/held_noise_cover.py runs/hcepl/HalfCheetah-v5-lerp-2 runs/hcbcsel2/HalfCheetah-v5-lerp-2
"""

from __future__ import annotations

import sys
from pathlib import Path

from stall_pose import TASK, learner_pose, level_cell  # type: ignore[import-not-found]

from lerp.data.rollouts import noise_rollouts
from lerp.policies import BCPolicy

LEVELS = (0.0, 0.1, 0.3, 0.5, 0.75, 0.95)
HOLDS = (1, 10, 30)


def main() -> None:
    print("| run | hold | " + " | ".join(f"eta {e:g}: near / return / vel" for e in LEVELS) + " |")
    print("|---|---|" + "---|" * len(LEVELS))
    for folder in map(Path, sys.argv[1:]):
        mean, std, _, pose = learner_pose(folder)
        bc = BCPolicy.load(folder / "bc")
        for hold in HOLDS:
            trajs = noise_rollouts(TASK, bc, LEVELS, 3, seed=5, hold=hold)
            cells = [level_cell([t for t in trajs if t.eta == eta], mean, std, pose) for eta in LEVELS]
            print(f"| {folder.parent.name}/{folder.name} | {hold} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
