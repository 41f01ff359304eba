"""Two `lerp analyze` reports of the same seeds, one reward metric side by side: per seed, then mean +- std and
the 95% bootstrap interval of the mean paired difference that results/compare_lever.py gives.

    python results/compare_analysis.py --base BASE/report.json --lever LEVER/report.json --name NAME \
        [--metric corr_better]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from compare_lever import paired_interval  # type: ignore[import-not-found]


def by_seed(path: Path, metric: str) -> dict[tuple[str, int], float]:
    runs = json.loads(path.read_text())["runs"]
    return {(r["task"], int(r["seed"])): float(r[metric]) for r in runs}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--base", required=True, type=Path)
    ap.add_argument("--lever", required=True, type=Path)
    ap.add_argument("--name", default="lever")
    ap.add_argument("--metric", default="corr_better")
    args = ap.parse_args()
    base, lever = by_seed(args.base, args.metric), by_seed(args.lever, args.metric)
    keys = sorted(set(base) & set(lever))
    print(f"| task | seed | base {args.metric} | {args.name} |")
    print("|---|---|---|---|")
    for k in keys:
        print(f"| {k[0]} | {k[1]} | {base[k]:.2f} | {lever[k]:.2f} |")
    b, v = np.array([base[k] for k in keys]), np.array([lever[k] for k in keys])
    low, high = paired_interval(v - b)
    print(f"\n{len(keys)} seeds: base {b.mean():.2f} +- {b.std():.2f}, {args.name} {v.mean():.2f} +- {v.std():.2f}; "
          f"paired difference {np.mean(v - b):+.2f} [{low:+.2f}, {high:+.2f}]; "
          f"higher on {int((v > b).sum())} of {len(keys)}")


if __name__ == "__main__":
    main()
