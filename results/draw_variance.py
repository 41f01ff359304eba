"""How much of a run's outcome is chance of the reward's training, and how much PPO's? Per seed, the same data
(everything up to the pairs shared) with the reward retrained on independent streams (``--reward-draw N``) and,
on the base reward, PPO retrained on independent streams (``--rl-draw N``); nothing is rerun here.

    python results/draw_variance.py --task HalfCheetah-v5 --base runs/hcepl \\
        --reward runs/hcdraw-reward runs/hcdraw-reward2 --rl runs/hcdraw-rl runs/hcdraw-rl2

Prints, per seed, the learner's true return under each draw and whether it beats the demonstrations' mean with
at least their forward progress; then how often a redraw flips that verdict, and the spread of the returns
within a seed (by redrawing the reward, by redrawing PPO) beside the spread between seeds.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from compare_lever import paired_interval  # type: ignore[import-not-found]

from lerp.analysis.table import beats_with_progress


def outcome(folder: Path) -> tuple[float, bool] | None:
    path = folder / "report.json"
    if not path.exists():
        return None
    report = json.loads(path.read_text())
    return float(report["rl"]["mean"]), bool(beats_with_progress(report))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", default="HalfCheetah-v5")
    parser.add_argument("--method", default="lerp")
    parser.add_argument("--base", required=True, help="folder of the base runs (draw 0 of both)")
    parser.add_argument("--reward", nargs="*", default=[], help="folders of runs with the reward redrawn")
    parser.add_argument("--rl", nargs="*", default=[], help="folders of runs with PPO redrawn")
    parser.add_argument("--seeds", default="0-8")
    args = parser.parse_args()
    lo, hi = (int(x) for x in args.seeds.split("-"))
    arms = [("base", args.base)] + [(f"reward {Path(d).name}", d) for d in args.reward] + \
        [(f"PPO {Path(d).name}", d) for d in args.rl]
    print("| seed | " + " | ".join(name for name, _ in arms) + " |")
    print("|---|" + "---|" * len(arms))
    table: dict[int, dict[str, tuple[float, bool]]] = {}
    for seed in range(lo, hi + 1):
        row = {}
        for name, folder in arms:
            got = outcome(Path(folder) / f"{args.task}-{args.method}-{seed}")
            if got is not None:
                row[name] = got
        table[seed] = row
        cells = [f"{row[n][0]:.0f}{' **b**' if row[n][1] else ''}" if n in row else "" for n, _ in arms]
        print(f"| {seed} | " + " | ".join(cells) + " |")

    def spread(kind: str) -> tuple[list[float], int, int]:
        """Within-seed standard deviations over the base and the ``kind`` redraws, verdict flips, pairs."""
        stds, flips, pairs = [], 0, 0
        for row in table.values():
            names = ["base"] + [n for n, _ in arms if n.startswith(kind)]
            got = [row[n] for n in names if n in row]
            if len(got) < 2 or "base" not in row:
                continue
            stds.append(float(np.std([g[0] for g in got], ddof=1)))
            for g in got[1:]:
                pairs += 1
                flips += g[1] != row["base"][1]
        return stds, flips, pairs

    print()
    base = [row["base"][0] for row in table.values() if "base" in row]
    print(f"between seeds (base runs): std {np.std(base, ddof=1):.0f} over {len(base)} seeds; "
          f"{sum(row['base'][1] for row in table.values() if 'base' in row)} beat")
    for name, _ in arms[1:]:  # each redraw as if it were a lever: the null a lever's interval must clear
        diffs = [row[name][0] - row["base"][0] for row in table.values() if name in row and "base" in row]
        if len(diffs) < 2:
            continue
        low, high = paired_interval(np.asarray(diffs))
        print(f"{name} minus base, paired over {len(diffs)} seeds: {np.mean(diffs):+.0f} [{low:+.0f}, {high:+.0f}]")
    every = [g for row in table.values() for g in row.values()]
    print(f"every draw of the base's config pooled: {len(every)} runs, mean {np.mean([g[0] for g in every]):.0f}, "
          f"{sum(g[1] for g in every)} beat ({np.mean([g[1] for g in every]):.0%})")
    for kind, label in (("reward", "reward redrawn"), ("PPO", "PPO redrawn")):
        stds, flips, pairs = spread(kind)
        if not stds:
            continue
        counts = [sum(row[n][1] for row in table.values() if n in row) for n, _ in arms if n.startswith(kind)]
        print(f"{label}: within-seed std {np.mean(stds):.0f} (mean over {len(stds)} seeds; median "
              f"{np.median(stds):.0f}); the verdict flips in {flips} of {pairs} redraws; seeds that beat per "
              f"redraw: {', '.join(map(str, counts))}")


if __name__ == "__main__":
    main()
