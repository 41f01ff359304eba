#!/usr/bin/env bash
# Reproduce results/mujoco-quick.md: the quick preset, objectives lerp and drex, seeds 0-2, one task.
# The drex run of a seed reuses that seed's lerp run up to the pairs (same demonstrator, demos, BC,
# rollouts and pairs), so the two objectives are compared on identical data.
#   bash results/run_quick.sh HalfCheetah-v5     (about 13 min per lerp run, 9 per drex run, on one core)
set -euo pipefail
task=${1:?task}
runs=${RUNS:-runs}
for seed in 0 1 2; do
  lerp run --task "$task" --preset quick --objective lerp --seed "$seed" --out "$runs/$task-lerp-$seed"
  lerp run --task "$task" --preset quick --objective drex --seed "$seed" --out "$runs/$task-drex-$seed" \
    --reuse "$runs/$task-lerp-$seed"
done
