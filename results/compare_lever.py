"""One lever against its base runs, seed by seed (the reports of finished runs; nothing is rerun).

    python results/compare_lever.py --base runs/Hopper-v5-lerp-0 ... --lever runs/lever-bcinit/Hopper-v5-lerp-0 ...

Pairs base and lever runs by (task, seed). Per seed: the demonstrations' mean return and progress, then for
base and lever the stochastic return, episode length and progress, the deterministic return, and whether it
beats the demonstrations' mean with at least their progress ("beats+"). Last, per task: mean +- std, the
count of seeds that beat with progress, and a 95% bootstrap interval (scipy) of the mean paired difference.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from scipy.stats import bootstrap

from lerp.analysis.table import beats_with_progress


def paired_interval(diff: np.ndarray) -> tuple[float, float]:
    """The 95% bootstrap interval of the mean of paired differences (percentile, 10000 resamples, seed 0): the
    interval of every lever table in results/levers.md."""
    ci = bootstrap((np.asarray(diff),), np.mean, n_resamples=10_000, method="percentile",
                   rng=np.random.default_rng(0)).confidence_interval
    return float(ci.low), float(ci.high)


def load(folder: str) -> dict:
    r = json.loads((Path(folder) / "report.json").read_text())
    rl, d = r["rl"], r["demos"]
    beats = beats_with_progress(r)  # the criterion of `lerp table`
    return {"task": r["task"], "seed": r["seed"], "demos": d["mean"], "demos_m": d["mean_progress"],
            "ret": rl["mean"], "len": rl["mean_length"], "m": rl["mean_progress"], "det": rl["other_mode"]["mean"],
            "beats": beats}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--base", nargs="+", required=True)
    ap.add_argument("--lever", nargs="+", required=True)
    ap.add_argument("--name", default="lever")
    args = ap.parse_args()
    base = {(r["task"], r["seed"]): r for r in map(load, args.base)}
    lever = {(r["task"], r["seed"]): r for r in map(load, args.lever)}
    keys = sorted(set(base) & set(lever))

    def cell(r: dict) -> str:
        flag = " **beats+**" if r["beats"] else ""
        return f"{r['ret']:.0f}, {r['len']:.0f}, {r['m']:.1f} m, det {r['det']:.0f}{flag}"

    print(f"| task | seed | demos (return, m) | base (return, length, m, det) | {args.name} |")
    print("|---|---|---|---|---|")
    for k in keys:
        b, v = base[k], lever[k]
        print(f"| {k[0]} | {k[1]} | {b['demos']:.0f}, {b['demos_m']:.1f} m | {cell(b)} | {cell(v)} |")
    print()
    print(f"| task | seeds | base mean +- std | base beats+ | {args.name} mean +- std | {args.name} beats+ "
          "| paired difference (95% bootstrap) |")
    print("|---|---|---|---|---|---|---|")
    for task in sorted({k[0] for k in keys}):
        ks = [k for k in keys if k[0] == task]
        b = np.array([base[k]["ret"] for k in ks])
        v = np.array([lever[k]["ret"] for k in ks])
        diff = v - b
        if len(ks) > 1:
            low, high = paired_interval(diff)
            interval = f"{diff.mean():+.0f} [{low:+.0f}, {high:+.0f}]"
        else:
            interval = f"{diff.mean():+.0f}"
        print(f"| {task} | {len(ks)} | {b.mean():.0f} +- {b.std(ddof=1) if len(b) > 1 else 0:.0f} "
              f"| {sum(base[k]['beats'] for k in ks)} of {len(ks)} | {v.mean():.0f} +- "
              f"{v.std(ddof=1) if len(v) > 1 else 0:.0f} | {sum(lever[k]['beats'] for k in ks)} of {len(ks)} "
              f"| {interval} |")


if __name__ == "__main__":
    main()
