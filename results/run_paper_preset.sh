#!/usr/bin/env bash
# Issue 11's goal 3: LERP at the paper preset, one task, the seeds given, one after another, each into
# runs/paper/TASK-lerp-SEED with its log beside it (runs/paper/log-TASK-SEED.txt). Run it again on the same
# machine to go on: finished stages are skipped, the learner resumes from its last snapshot (every 250k steps).
# Two tasks at a time on two cores (about 700 learner steps/s each on the AVX2 machine: 4 hours of rl a run):
#   (nohup bash results/run_paper_preset.sh HalfCheetah-v5 1 2 > /dev/null 2>&1 &)
#   (nohup bash results/run_paper_preset.sh Hopper-v5 1 2 > /dev/null 2>&1 &)
# then: python results/paper_preset.py results/paper-preset results/paper-preset/runs/*-lerp-0 runs/paper/*-lerp-[12]
set -uo pipefail
cd "$(dirname "$0")/.."
[ -f .venv/bin/activate ] && . .venv/bin/activate
task=${1:?task}
shift
seeds=("$@")
[ "${#seeds[@]}" -gt 0 ] || seeds=(1 2)
mkdir -p runs/paper
for seed in "${seeds[@]}"; do
  log=runs/paper/log-$task-$seed.txt
  echo "=== start $(date -u +%FT%T)" >> "$log"
  lerp run --task "$task" --method lerp --preset paper --seed "$seed" --out "runs/paper/$task-lerp-$seed" >> "$log" 2>&1
  rc=$?
  echo "=== exit $rc $(date -u +%FT%T)" >> "$log"
  [ "$rc" -eq 0 ] || exit "$rc"
done
