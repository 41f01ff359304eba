"""Wall time of a whole quick-preset run, stage by stage, against the starting point of the speed-up work.

Runs ``lerp run --task HalfCheetah-v5 --preset quick --seed 0`` into a temporary folder, prints each
stage's seconds and, last, ``ratio: X``: the recorded starting total (BASELINE, measured on an idle
machine at commit BASELINE_COMMIT, before any change of the speed-up issue) divided by this run's total.
Goal: ratio >= 2.

    python benchmarks/quick_run.py [--task HalfCheetah-v5] [--seed 0] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BASELINE_COMMIT = "99f1223"
BASELINE: dict[str, float] = {"demonstrator": 31.9, "demos": 0.6, "unseen": 0.0, "bc": 5.1, "rollouts": 11.5,
                              "pairs": 0.2, "reward": 104.9, "rl": 166.7, "eval": 3.3}
"""Seconds per stage of the starting point: commit 99f1223 (session 3, after the layout change, before any
change of the speed-up issue), HalfCheetah-v5 quick seed 0, the other core busy with one single-threaded job
(as in a sweep running two runs at a time); total 324.3 s, learned policy 428.1 (results/benchmarks.md)."""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--task", default="HalfCheetah-v5")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--keep", default=None, help="run folder to keep (default: a temporary one)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.keep) if args.keep else Path(tmp) / "run"
        start = time.time()
        res = subprocess.run([sys.executable, "-m", "lerp.cli", "run", "--task", args.task, "--preset", "quick",
                              "--seed", str(args.seed), "--out", str(out)], capture_output=True, text=True)
        wall = time.time() - start
        if res.returncode != 0:
            raise SystemExit(res.stderr[-3000:])
        report = json.loads((out / "report.json").read_text())
    timing = report["timing"]
    total = sum(timing.values())
    for stage, seconds in timing.items():
        base = BASELINE.get(stage)
        print(f"{stage:<13} {seconds:8.1f} s" + (f"   (starting point {base:.1f} s)" if base else ""))
    print(f"{'total':<13} {total:8.1f} s   (wall {wall:.1f} s; learned policy {report['rl']['mean']:.1f}, "
          f"demonstrations {report['demos']['mean']:.1f})")
    if BASELINE:
        print(f"ratio: {sum(BASELINE.values()) / total:.3f}")
    else:
        print("ratio: 1.000 (no starting point recorded yet: this run is it)")


if __name__ == "__main__":
    main()
