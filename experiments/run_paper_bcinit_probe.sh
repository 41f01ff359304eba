#!/usr/bin/env bash
# A probe, not a result over seeds: the paper preset's Hopper-v5 seeds whose learner from scratch stayed below its
# demonstrations (1: 667, 2: about 230) given the learner from BC instead (`--learner-init bc`, 9 of 9 at the quick
# preset), on each seed's own demonstrations, rollouts, pairs and reward (--reuse), for the quick preset's 600k
# PPO steps with the paper's PPO settings. One run at a time, into runs/paper-bcinit/Hopper-v5-lerp-SEED:
#   (nohup bash experiments/run_paper_bcinit_probe.sh 2 1 > /dev/null 2>&1 &)
# then: python -m experiments.paper_preset --out results/paper-preset-bcinit --collect runs/paper-bcinit/Hopper-v5-lerp-?
set -uo pipefail
cd "$(dirname "$0")/.."
[ -f .venv/bin/activate ] && . .venv/bin/activate
mkdir -p runs/paper-bcinit
for seed in "$@"; do
  log=runs/paper-bcinit/log-Hopper-v5-$seed.txt
  echo "=== start $(date -u +%FT%T)" >> "$log"
  lerp run --task Hopper-v5 --method lerp --preset paper --seed "$seed" --learner-init bc --rl-steps 600000 \
    --curve-every 100000 --reuse "runs/paper/Hopper-v5-lerp-$seed" --out "runs/paper-bcinit/Hopper-v5-lerp-$seed" \
    >> "$log" 2>&1
  echo "=== exit $? $(date -u +%FT%T)" >> "$log"
done
