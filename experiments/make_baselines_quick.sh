#!/usr/bin/env bash
# The inputs of results/baselines-quick.md from the finished runs of experiments/run_quick.sh and
# experiments/run_baselines.sh: Table 1's layout by `lerp summarize` (returns.md, returns.json), Table 2 and
# Figure 2 by `lerp analyze` (analysis/), then the condensed tables (tables.md) from those two JSON files.
set -euo pipefail
runs=${RUNS:-runs}
out=results/baselines-quick
mkdir -p "$out"
finished() { for d in "$@"; do [ -f "$d/report.json" ] && echo "$d"; done; }
lerp summarize $(finished "$runs"/{HalfCheetah,Hopper}-v5-{lerp,drex,less,gail,airl,ssrr,me-irl,giril}-?) \
  --out "$out/returns.md"
lerp analyze $(finished "$runs"/{HalfCheetah,Hopper}-v5-{drex,lerp,lerp-l,me-irl,less,gail,airl,ssrr}-?) \
  --out "$out/analysis"
python -m experiments.baselines "$out" --out "$out/tables.md"
