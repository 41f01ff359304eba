"""One lever against several draws of its base, seed by seed: the lever's return minus the mean of the base's
draws of that seed (the base and its `--reward-draw`/`--rl-draw` redraws, results/draw_variance.py), with a 95%
bootstrap interval over the seeds, and how often each beats the demonstrations with their progress. A lever
measured against one draw of its base is measured against that draw's luck (results/levers.md, session 13).

    python results/lever_vs_draws.py --draws runs/hcepl runs/hcdraw-reward ... --lever runs/hcdemos0 [--task T]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from lerp.analysis.table import beats_with_progress as beats


def report(folder: Path, task: str, seed: int) -> dict | None:
    path = folder / f"{task}-lerp-{seed}" / "report.json"
    return json.loads(path.read_text()) if path.exists() else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--draws", nargs="+", type=Path, required=True)
    parser.add_argument("--lever", type=Path, required=True)
    parser.add_argument("--task", default="HalfCheetah-v5")
    args = parser.parse_args()
    diffs, lever_beats, draw_beats = [], [], []
    print(f"| seed | base, {len(args.draws)} draws: mean return (beat) | {args.lever.name} | "
          "lever minus the draws' mean |")
    print("|---|---|---|---|")
    for seed in range(100):
        lev = report(args.lever, args.task, seed)
        base = [r for r in (report(d, args.task, seed) for d in args.draws) if r is not None]
        if lev is None or not base:
            continue
        m = float(np.mean([r["rl"]["mean"] for r in base]))
        diffs.append(lev["rl"]["mean"] - m)
        lever_beats.append(beats(lev))
        draw_beats += [beats(r) for r in base]
        print(f"| {seed} | {m:.0f} ({sum(beats(r) for r in base)} of {len(base)}) | {lev['rl']['mean']:.0f} "
              f"({'beats' if beats(lev) else 'no'}) | {diffs[-1]:+.0f} |")
    d = np.array(diffs)
    rng = np.random.default_rng(0)
    boot = [rng.choice(d, len(d)).mean() for _ in range(10000)]
    lo, hi = np.percentile(boot, [2.5, 97.5])
    print(f"\nMean over seeds of (lever minus the base draws' mean): {d.mean():+.0f} [{lo:+.0f}, {hi:+.0f}] (95% "
          f"bootstrap over the {len(d)} seeds); beat: lever {sum(lever_beats)} of {len(d)}, base draws "
          f"{100 * np.mean(draw_beats):.0f}% of {len(draw_beats)}.")


if __name__ == "__main__":
    main()
