"""The condensed tables of results/baselines-quick.md, next to the paper's, from the JSON that
`lerp summarize` and `lerp analyze` wrote (results/make_baselines_quick.sh); nothing typed in by hand
but the paper's numbers below (Table 1 and Table 2 of the paper).

    python results/baselines_tables.py results/baselines-quick
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

PAPER_T1 = {  # Avg., Stdev. over nine trials (MuJoCo v2/v3, about 10M PPO steps); None: not in the paper
    "HalfCheetah-v5": {"bc": (393.4, 48.8), "random": (-291.6, 82.7), "drex": (908.0, 461.5), "gail": (-11.8, 22.5),
                       "less": (356.3, 482.5), "lerp": (1106.8, 26.3)},
    "Hopper-v5": {"bc": (973.2, 11.6), "random": (15.9, 8.9), "drex": (1541.1, 716.9), "gail": (1086.2, 569.0),
                  "less": (2347.0, 930.5), "lerp": (2808.6, 471.4)},
}
PAPER_T2 = {  # Pearson: synthetic, initial, unseen for drex, me-irl, lerp-l, lerp
    "HalfCheetah-v5": {"drex": (0.900, 0.748, 0.791), "me-irl": (0.820, 0.728, -0.372), "lerp-l": (0.908, 0.946, 0.830),
                       "lerp": (0.907, 0.778, 0.899)},
    "Hopper-v5": {"drex": (0.987, 0.991, -0.909), "me-irl": (0.866, 0.121, -0.893), "lerp-l": (0.994, 0.998, -0.830),
                  "lerp": (0.990, 0.993, -0.624)},
}
ORDER = ["bc", "random", "drex", "gail", "airl", "ssrr", "me-irl", "giril", "less", "lerp"]


def fmt(values: list[float], digits: int = 1) -> str:
    """Mean +- the standard deviation over seeds (numpy's, ddof 0, as `lerp summarize` and `lerp table`)."""
    a = np.asarray(values, dtype=float)
    return f"{a.mean():.{digits}f} +- {a.std():.{digits}f}" if len(a) > 1 else f"{a.mean():.{digits}f}"


def main() -> None:
    folder = Path(sys.argv[1])
    groups = json.loads((folder / "returns.json").read_text())["groups"]
    tasks = sorted({g["task"] for g in groups})
    print("### Returns (Table 1's layout; stochastic policy, 10 episodes; mean +- std over seeds; "
          "`beats+`: seeds above the demonstrations' mean with at least their progress)\n")
    print("| task | method | seeds | here | progress (m) | beats+ | paper (nine trials) |")
    print("|---|---|---|---|---|---|---|")
    for task in tasks:
        by = {g["objective"]: g for g in groups if g["task"] == task}
        ref = by.get("lerp") or next(iter(by.values()))
        demos = fmt(ref["demos_mean"]) if len(by) else "-"
        print(f"| {task} | demonstrations | {len(ref['seeds'])} | {demos} | {fmt(ref['demos_progress'])} | | |")
        for name in ORDER:
            paper = PAPER_T1[task].get(name)
            ptxt = f"{paper[0]:.1f} +- {paper[1]:.1f}" if paper else "not in Table 1"
            if name in ("bc", "random"):
                lerp = by.get("lerp")
                if lerp:
                    print(f"| {task} | {name} | {len(lerp['seeds'])} | {fmt(lerp[name])} | | | {ptxt} |")
                continue
            g = by.get(name)
            if g is None:
                print(f"| {task} | {name} | 0 | not run | | | {ptxt} |")
                continue
            beats = sum(r > d and p >= dp for r, d, p, dp in
                        zip(g["rl"], g["demos_mean"], g["rl_progress"], g["demos_progress"], strict=True))
            print(f"| {task} | {name} | {len(g['seeds'])} | {fmt(g['rl'])} | {fmt(g['rl_progress'])} | "
                  f"{beats} of {len(g['seeds'])} | {ptxt} |")
    analysis = json.loads((folder / "analysis" / "report.json").read_text())["runs"]
    print("\n### Reward correlations (Table 2's layout; Pearson of predicted and true returns, mean +- std over "
          "seeds; the paper's beside it)\n")
    print("| task | method | seeds | synthetic | paper | initial | paper | unseen (paper) | test-pair accuracy, "
          "entire / similar |")
    print("|---|---|---|---|---|---|---|---|---|")
    for task in tasks:
        for name in ["drex", "me-irl", "lerp-l", "lerp", "less", "gail", "airl", "ssrr"]:
            rs = [r for r in analysis if r["task"] == task and r["method"] == name]
            if not rs:
                continue
            p = PAPER_T2[task].get(name)
            syn = fmt([r["corr_synthetic"] for r in rs], 3)
            ini = fmt([r["corr_initial"] for r in rs], 3)
            acc = f"{fmt([r['pref_acc_entire'] for r in rs], 3)} / {fmt([r['pref_acc_similar'] for r in rs], 3)}"
            ps = (f"{p[0]:.3f}", f"{p[1]:.3f}", f"not made here ({p[2]:.3f})") if p else ("-", "-", "-")
            print(f"| {task} | {name} | {len(rs)} | {syn} | {ps[0]} | {ini} | {ps[1]} | {ps[2]} | {acc} |")


if __name__ == "__main__":
    main()
