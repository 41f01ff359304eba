#!/usr/bin/env bash
# Reproduce results/baselines-quick.md for one task: the quick preset, seeds 0-2, the baselines GAIL, AIRL,
# SSRR and ME-IRL end to end, GIRIL (seed 0), and LERP-L up to its reward (Table 2), each reusing the seed's LERP run of
# experiments/run_quick.sh up to the pairs (the same demonstrator, demonstrations, BC, rollouts and held-out
# pairs as LERP, D-REX and LESS). SSRR reuses the seed's AIRL run (its first step). LERP-L's reward is
# trained in float32, as the LERP and D-REX rewards of those runs were.
#   bash experiments/run_quick.sh HalfCheetah-v5 && bash experiments/run_baselines.sh HalfCheetah-v5
set -euo pipefail
task=${1:?task}
runs=${RUNS:-runs}
seeds=${SEEDS:-0 1 2}
for seed in $seeds; do
  base=(--task "$task" --preset quick --seed "$seed")
  lerp_run="$runs/$task-lerp-$seed"
  lerp run "${base[@]}" --method lerp-l --out "$runs/$task-lerp-l-$seed" --reuse "$lerp_run" --until reward \
    --reward-precision float32
  lerp run "${base[@]}" --method airl --out "$runs/$task-airl-$seed" --reuse "$lerp_run"
  lerp run "${base[@]}" --method ssrr --out "$runs/$task-ssrr-$seed" --reuse "$runs/$task-airl-$seed"
  for method in gail me-irl; do
    lerp run "${base[@]}" --method "$method" --out "$runs/$task-$method-$seed" --reuse "$lerp_run"
  done
done
# GIRIL: seed 0 by default (results/baselines-quick has seed 0 only); GIRIL_SEEDS="0 1 2" for all three
for seed in ${GIRIL_SEEDS:-0}; do
  lerp run --task "$task" --preset quick --seed "$seed" --method giril --out "$runs/$task-giril-$seed" \
    --reuse "$runs/$task-lerp-$seed"
done
