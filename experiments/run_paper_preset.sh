#!/usr/bin/env bash
# LERP at the paper preset, one task, the seeds given, one after another, each into
# runs/paper/TASK-lerp-SEED with its log beside it (runs/paper/log-TASK-SEED.txt). Run it again on the same
# machine to go on: finished stages are skipped, the learner resumes from its last snapshot (every 250k steps).
# Two tasks at a time on two cores (about 700 learner steps/s each on the AVX2 machine: 4 hours of rl a run):
#   (nohup bash experiments/run_paper_preset.sh HalfCheetah-v5 0 1 2 > /dev/null 2>&1 &)
#   (nohup bash experiments/run_paper_preset.sh Hopper-v5 0 1 2 > /dev/null 2>&1 &)
# then: python -m experiments.paper_preset --out results/paper-preset --collect runs/paper/*-lerp-?
# A lever on the same data: EXTRA holds `lerp run` options and SUFFIX names the folders, e.g. PPO with a cap on each
# rollout's change (results/ppo-stability.md), reusing every stage before the learner from the seed's own run:
#   (EXTRA="--target-kl 0.05" SUFFIX=-kl005 nohup bash experiments/run_paper_preset.sh HalfCheetah-v5 2 > /dev/null 2>&1 &)
set -uo pipefail
cd "$(dirname "$0")/.."
[ -f .venv/bin/activate ] && . .venv/bin/activate
task=${1:?task}
shift
seeds=("$@")
[ "${#seeds[@]}" -gt 0 ] || seeds=(1 2)
mkdir -p runs/paper
for seed in "${seeds[@]}"; do
  suffix=${SUFFIX:-}
  log=runs/paper/log-$task-$seed$suffix.txt
  reuse=()
  [ -n "$suffix" ] && [ -d "runs/paper/$task-lerp-$seed" ] && reuse=(--reuse "runs/paper/$task-lerp-$seed")
  echo "=== start $(date -u +%FT%T) ${EXTRA:-}" >> "$log"
  # shellcheck disable=SC2086  # EXTRA is a list of options
  lerp run --task "$task" --method lerp --preset paper --seed "$seed" ${EXTRA:-} "${reuse[@]}" \
    --out "runs/paper/$task-lerp-$seed$suffix" >> "$log" 2>&1
  rc=$?
  echo "=== exit $rc $(date -u +%FT%T)" >> "$log"
  [ "$rc" -eq 0 ] || exit "$rc"
done
