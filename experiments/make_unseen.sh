#!/usr/bin/env bash
# Better "unseen" agents for the reward analysis: PPO on the true reward, trained 400k steps past the
# demonstrator's target, every checkpoint after it rolled out twice (seed 0 of each task).
set -euo pipefail
for task in HalfCheetah-v5 Hopper-v5 Walker2d-v5; do
  lerp run --task "$task" --preset quick --seed 0 --unseen-steps 400000 --until unseen --out "runs/unseen/$task"
done
