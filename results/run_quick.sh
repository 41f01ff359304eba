#!/usr/bin/env bash
# Reproduce results/mujoco-quick.md and results/reward-inference.md for one task: the quick preset,
# seeds 0-2, objectives lerp and drex end to end, and lerp-l up to the reward (the reward analysis needs
# no RL). The drex and lerp-l runs of a seed reuse that seed's lerp run up to the pairs (same
# demonstrator, demos, BC, rollouts and pairs), so the objectives are compared on identical data.
#   bash results/run_quick.sh HalfCheetah-v5            (about 12 min per lerp run, 9 per drex run)
#   RUNS=runs FROM=old-runs bash results/run_quick.sh Hopper-v5   (also reuse matching stages of FROM)
#   STEPS=reward bash results/run_quick.sh Walker2d-v5  (every objective up to the reward only)
set -euo pipefail
task=${1:?task}
runs=${RUNS:-runs}
until_stage=${STEPS:-}
seeds=${SEEDS:-0 1 2}
for seed in $seeds; do
  base=(--task "$task" --preset quick --seed "$seed")
  stop=()
  if [ -n "$until_stage" ]; then stop=(--until "$until_stage"); fi
  from=()
  if [ -n "${FROM:-}" ]; then from=(--reuse "$FROM/$task-lerp-$seed"); fi
  lerp run "${base[@]}" --objective lerp --out "$runs/$task-lerp-$seed" "${from[@]}" "${stop[@]}"
  lerp run "${base[@]}" --objective drex --out "$runs/$task-drex-$seed" --reuse "$runs/$task-lerp-$seed" \
    "${stop[@]}"
  lerp run "${base[@]}" --objective lerp-l --out "$runs/$task-lerp-l-$seed" --reuse "$runs/$task-lerp-$seed" \
    --until reward
done
