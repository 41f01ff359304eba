#!/usr/bin/env bash
# Table 1 at the quick preset with the landed defaults: every run made by `lerp sweep` into one sweep folder,
# their reports collected under results/table1-quick/runs/, and the table made from those reports alone.
#
#   bash experiments/table1_quick.sh            # run (or resume) every phase, then collect and tabulate
#   bash experiments/table1_quick.sh collect    # only collect the finished runs' reports and remake the table
#
# Rerunning resumes: finished runs are skipped, interrupted ones go on from their last stage (the learner
# from its snapshot). Phases run in order of what the defaults rest on; all share SWEEP's shared stages.
set -euo pipefail
cd "$(dirname "$0")/.."
SWEEP=${SWEEP:-sweeps/table1-quick}
OUT=${OUT:-results/table1-quick}

phases=(
  # the tasks that end at a fall, where the learner starts from BC: LERP, D-REX and GAIL on nine seeds,
  # three seeds at a time so that a partial sweep covers both tasks
  "--tasks Hopper-v5,Walker2d-v5 --methods lerp,drex,gail --seeds 0-2"
  "--tasks Hopper-v5,Walker2d-v5 --methods lerp,drex,gail --seeds 3-5"
  "--tasks Hopper-v5,Walker2d-v5 --methods lerp,drex,gail --seeds 6-8"
  # HalfCheetah-v5 (learner from scratch): LERP and D-REX on nine seeds
  "--tasks HalfCheetah-v5 --methods lerp,drex --seeds 0-8"
  # Ant-v5 and Humanoid-v5: LERP and D-REX on three seeds
  "--tasks Ant-v5,Humanoid-v5 --methods lerp,drex --seeds 0-2"
  # the paper's other columns on three seeds
  "--tasks HalfCheetah-v5,Hopper-v5,Walker2d-v5 --methods less,ssrr,lerp-l --seeds 0-2"
  "--tasks HalfCheetah-v5 --methods gail --seeds 0-2"
)

collect() {
  # each finished run's report (its learning curve inside) beside the table; nothing else of the run folder
  for report in "$SWEEP"/runs/*/report.json; do
    [ -e "$report" ] || continue
    run=$(basename "$(dirname "$report")")
    # a report of an older schema is made again from its run folder, so that every report says its learner
    if grep -q '"schema_version": 2' "$report"; then lerp report --out "$(dirname "$report")" > /dev/null; fi
    mkdir -p "$OUT/runs/$run"
    cp "$report" "$OUT/runs/$run/report.json"
  done
  lerp table "$OUT/runs" --out "$OUT"
}

if [ "${1:-}" != collect ]; then
  for phase in "${phases[@]}"; do
    # shellcheck disable=SC2086
    lerp sweep $phase --preset quick --out "$SWEEP"
    collect
  done
fi
collect
