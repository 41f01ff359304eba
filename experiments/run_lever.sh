#!/usr/bin/env bash
# One lever on nine seeds: rerun the stages a change touches on top of finished base runs (everything
# upstream is copied with --reuse; the base run's reward precision is kept, float32 for runs made before the
# setting existed, whose reward is then retrained on the same pairs, the same seed and arithmetic).
# METHOD (default lerp) names the method the new runs use: another method on the base runs' data.
#   bash experiments/run_lever.sh OUT TASK "BASE_RUN..." -- LERP_RUN_OPTIONS...
# e.g. bash experiments/run_lever.sh runs/lever-bcinit Hopper-v5 "runs/Hopper-v5-lerp-0 ..." -- --learner-init bc
#      METHOD=drex bash experiments/run_lever.sh runs/methods HalfCheetah-v5 "runs/hc9/HalfCheetah-v5-lerp-0 ..."
# then: python -m experiments.lever returns --base BASE_FOLDER --lever OUT --name NAME
set -euo pipefail
method=${METHOD:-lerp}; out=${1:?out}; task=${2:?task}; bases=${3:?base runs}; shift 3; [ "${1:-}" = "--" ] && shift
for base in $bases; do
  seed=$(python -c "import json,sys; print(json.load(open(sys.argv[1]))['seed'])" "$base/config.json")
  prec=$(python -c "import json,sys; print(json.load(open(sys.argv[1]))['reward'].get('precision', 'float32'))" \
    "$base/config.json")
  lerp run --task "$task" --preset quick --seed "$seed" --method "$method" --reward-precision "$prec" \
    --reuse "$base" --out "$out/$task-$method-$seed" "$@"
done
