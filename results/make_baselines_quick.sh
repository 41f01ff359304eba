#!/usr/bin/env bash
# The tables of results/baselines-quick.md from the finished runs of results/run_quick.sh and
# results/run_baselines.sh (and GIRIL seed 0, see the file): Table 1's layout by `lerp summarize`,
# Table 2 and Figure 2 by `lerp analyze`.
set -euo pipefail
runs=${RUNS:-runs}
out=results/baselines-quick
mkdir -p "$out"
finished() { for d in "$@"; do [ -f "$d/report.json" ] && echo "$d"; done; }
lerp summarize $(finished "$runs"/{HalfCheetah,Hopper}-v5-{lerp,drex,less,gail,airl,ssrr,me-irl,giril}-?) \
  --out "$out/returns.md"
lerp analyze $(finished "$runs"/{HalfCheetah,Hopper}-v5-{drex,lerp,lerp-l,me-irl,less,gail,airl,ssrr}-?) \
  --out "$out/analysis"
