#!/usr/bin/env bash
# Reproduce results/mujoco-quick.md for one task: the quick preset, seeds 0-2, methods lerp, drex and less
# end to end. The drex and less runs of a seed reuse that seed's lerp run up to the pairs (same
# demonstrator, demos, BC, rollouts and pairs), so the objectives are compared on identical data.
# LERPL=1 adds lerp-l up to the reward (Table 2's column). Then the tables: python -m experiments.regenerate
# results/mujoco-quick after copying each run's report.json to results/mujoco-quick/RUN/.
#   bash experiments/run_quick.sh HalfCheetah-v5            (about 10 min per lerp run, 5 per drex/less run)
#   SEEDS="0 1 2 3 4 5 6 7 8" RUNS=runs bash experiments/run_quick.sh Hopper-v5
set -euo pipefail
task=${1:?task}
runs=${RUNS:-runs}
seeds=${SEEDS:-0 1 2}
for seed in $seeds; do
  base=(--task "$task" --preset quick --seed "$seed")
  lerp run "${base[@]}" --method lerp --out "$runs/$task-lerp-$seed"
  for method in drex less; do
    lerp run "${base[@]}" --method "$method" --out "$runs/$task-$method-$seed" --reuse "$runs/$task-lerp-$seed"
  done
  if [ -n "${LERPL:-}" ]; then
    lerp run "${base[@]}" --method lerp-l --out "$runs/$task-lerp-l-$seed" --reuse "$runs/$task-lerp-$seed" \
      --until reward
  fi
done
