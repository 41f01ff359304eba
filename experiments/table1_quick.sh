#!/usr/bin/env bash
# Table 1 at the quick preset with the landed defaults: every run made by `lerp sweep` into one sweep folder,
# their reports collected under OUT/runs/ (on Atari the shared stages' under OUT/shared/: the games' data checks),
# and the table made from the runs' reports alone.
#
#   bash experiments/table1_quick.sh                    # MuJoCo: run (or resume) every phase, collect, tabulate
#   bash experiments/table1_quick.sh collect            # only collect the finished runs' reports and remake the table
#   TABLE=atari bash experiments/table1_quick.sh        # the seven Atari games (sweeps/table1-atari-quick,
#                                                       # results/table1-atari-quick); `collect` as above
#
# Rerunning resumes: finished runs are skipped, interrupted ones go on from their last stage (the demonstrator
# and the learner from their snapshots). Phases run in order of what the table rests on; all share SWEEP's
# shared stages. An Atari run at the quick preset takes 40-90 minutes on one core here, one of the games with
# longer quick budgets (lerp.envs.atari.SLOW_GAMES) hours: Enduro's seed-0 LERP run 5.7.
set -euo pipefail
cd "$(dirname "$0")/.."
TABLE=${TABLE:-mujoco}
case $TABLE in
  mujoco) SWEEP=${SWEEP:-sweeps/table1-quick}; OUT=${OUT:-results/table1-quick} ;;
  atari) SWEEP=${SWEEP:-sweeps/table1-atari-quick}; OUT=${OUT:-results/table1-atari-quick} ;;
  *) echo "TABLE is mujoco or atari, not $TABLE" >&2; exit 2 ;;
esac
GAMES=ALE/Enduro-v5,ALE/KungFuMaster-v5,ALE/Pong-v5,ALE/Qbert-v5,ALE/Seaquest-v5,ALE/SpaceInvaders-v5,ALE/MsPacman-v5

mujoco_phases=(
  # the tasks that end at a fall, where the learner starts from BC: LERP, D-REX and GAIL on nine seeds,
  # three seeds at a time so that a partial sweep covers both tasks
  "--tasks Hopper-v5,Walker2d-v5 --methods lerp,drex,gail --seeds 0-2"
  "--tasks Hopper-v5,Walker2d-v5 --methods lerp,drex,gail --seeds 3-5"
  "--tasks Hopper-v5,Walker2d-v5 --methods lerp,drex,gail --seeds 6-8"
  # Ant-v5 and Humanoid-v5 (learner from BC): LERP and D-REX on three seeds
  "--tasks Ant-v5,Humanoid-v5 --methods lerp,drex --seeds 0-2"
  # HalfCheetah-v5 (learner from scratch): LERP and D-REX on nine seeds
  "--tasks HalfCheetah-v5 --methods lerp,drex --seeds 0-8"
  # the paper's other columns on three seeds
  "--tasks HalfCheetah-v5,Hopper-v5,Walker2d-v5 --methods less,ssrr,lerp-l --seeds 0-2"
  "--tasks HalfCheetah-v5 --methods gail --seeds 0-2"
)

atari_phases=(
  # every game of Table 1 with a value first (LERP and D-REX on the same data), then three seeds
  "--tasks $GAMES --methods lerp,drex --seeds 0"
  "--tasks $GAMES --methods lerp,drex --seeds 1-2"
  # Table 1's Atari baselines on two games
  "--tasks ALE/KungFuMaster-v5,ALE/MsPacman-v5 --methods gail,giril --seeds 0-2"
)
if [ "$TABLE" = atari ]; then phases=("${atari_phases[@]}"); else phases=("${mujoco_phases[@]}"); fi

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
  # on Atari the shared stages' report and checkpoint list too: their data checks (demonstrations against random
  # play, the noise curve) and the demonstrator's freeze are what docs/atari.md cites for the games' data
  if [ "$TABLE" = atari ]; then
    for report in "$SWEEP"/shared/*/report.json; do
      [ -e "$report" ] || continue
      shared=$(dirname "$report")
      mkdir -p "$OUT/shared/$(basename "$shared")/demonstrator"
      cp "$report" "$OUT/shared/$(basename "$shared")/report.json"
      cp "$shared/demonstrator/demonstrator.json" "$OUT/shared/$(basename "$shared")/demonstrator/demonstrator.json"
    done
  fi
  lerp table "$OUT/runs" --out "$OUT" --paper
  # what the defaults reach, from the MuJoCo table's runs; into the README when OUT is the committed table
  if [ "$TABLE" = mujoco ] && [ "$(realpath "$OUT")" = "$(realpath results/table1-quick)" ]; then
    python -m experiments.reaches results/table1-quick/runs --out results/table1-quick/reaches.md --readme README.md
  elif [ "$TABLE" = mujoco ]; then
    python -m experiments.reaches "$OUT/runs" --out "$OUT/reaches.md"
  fi
}

if [ "${1:-}" != collect ]; then
  for phase in "${phases[@]}"; do
    # shellcheck disable=SC2086
    lerp sweep $phase --preset quick --out "$SWEEP"
    collect
  done
fi
collect
