#!/usr/bin/env bash
# Atari at the quick preset: LERP on three seeds, D-REX on the same data (--reuse), two runs at a time.
#   bash experiments/run_atari_quick.sh GAME OUT "SLOT_A_JOBS" "SLOT_B_JOBS"   (jobs: lerp-0 drex-0 ...;
#   wait:RUN waits for RUN's report, e.g. wait:lerp-0; a D-REX job waits for its seed's LERP pairs)
# e.g. bash experiments/run_atari_quick.sh KungFuMaster runs/kfm "lerp-0 lerp-2 drex-1" "lerp-1 drex-0 drex-2"
# then: python -m experiments.atari tables --out results/atari-quick/GAME --collect runs/kfm/KungFuMaster-*
set -uo pipefail
game=${1:?game}; out=${2:?out}; a=${3:-}; b=${4:-}
job() {
  if [[ $1 == wait:* ]]; then
    while [ ! -e "$out/$game-${1#wait:}/report.json" ]; do sleep 30; done
    return 0
  fi
  local method=${1%-*} seed=${1##*-}
  local run="$out/$game-$method-$seed"
  [ -e "$run/report.json" ] && return 0
  local reuse=()
  [ "$method" != lerp ] && reuse=(--reuse "$out/$game-lerp-$seed")
  while [ "$method" != lerp ] && [ ! -e "$out/$game-lerp-$seed/pairs" ]; do sleep 30; done
  lerp run --task "ALE/$game-v5" --method "$method" --preset quick --seed "$seed" --out "$run" "${reuse[@]}" \
    > "$out/$method-$seed.log" 2>&1
}
slot() { for j in $1; do job "$j"; done; }
slot "$a" & slot "$b" & wait
