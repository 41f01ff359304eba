"""The condensed tables of results/baselines-quick.md, beside the paper's: returns in Table 1's layout and reward
correlations in Table 2's, from the JSON that ``lerp summarize`` (``returns.json``) and ``lerp analyze``
(``analysis/report.json``) wrote for the folder (experiments/make_baselines_quick.sh). Nothing is typed in by hand
but the paper's Table 2 below (its Table 1 is in ``lerp.analysis.paper``).

    python -m experiments.baselines results/baselines-quick [--out results/baselines-quick/tables.md]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from experiments.common import beats, emit, ms
from lerp.analysis.paper import TABLE1
from lerp.io import read_json

PAPER_T2 = {  # Pearson: synthetic, initial, unseen for drex, me-irl, lerp-l, lerp
    "HalfCheetah-v5": {"drex": (0.900, 0.748, 0.791), "me-irl": (0.820, 0.728, -0.372), "lerp-l": (0.908, 0.946, 0.830),
                       "lerp": (0.907, 0.778, 0.899)},
    "Hopper-v5": {"drex": (0.987, 0.991, -0.909), "me-irl": (0.866, 0.121, -0.893), "lerp-l": (0.994, 0.998, -0.830),
                  "lerp": (0.990, 0.993, -0.624)},
}
ORDER = ["bc", "random", "drex", "gail", "airl", "ssrr", "me-irl", "giril", "less", "lerp"]
T2_ORDER = ["drex", "me-irl", "lerp-l", "lerp", "less", "gail", "airl", "ssrr"]


def _beats(g: dict, i: int) -> bool:
    """The library's verdict on seed ``i`` of a `lerp summarize` group."""
    return beats({"rl": {"mean": g["rl"][i], "mean_progress": g["rl_progress"][i]},
                  "demos": {"mean": g["demos_mean"][i], "mean_progress": g["demos_progress"][i]}})


def tables(folder: Path) -> str:
    groups = read_json(folder / "returns.json")["groups"]
    tasks = sorted({g["task"] for g in groups})
    lines = ["### Returns (Table 1's layout; stochastic policy, 10 episodes; mean +- sample std over seeds; "
             "`beats+`: seeds above the demonstrations' mean with at least their progress)", "",
             "| task | method | seeds | here | progress (m) | beats+ | paper (nine trials) |",
             "|---|---|---|---|---|---|---|"]
    for task in tasks:
        by = {g["objective"]: g for g in groups if g["task"] == task}
        ref = by.get("lerp") or next(iter(by.values()))
        lines.append(f"| {task} | demonstrations | {len(ref['seeds'])} | {ms(ref['demos_mean'], 1)} | "
                     f"{ms(ref['demos_progress'], 1)} | | |")
        for name in ORDER:
            paper = TABLE1[task].get(name)
            ptxt = f"{paper[0]:.1f} +- {paper[1]:.1f}" if paper else "not in Table 1"
            if name in ("bc", "random"):
                lines.append(f"| {task} | {name} | {len(ref['seeds'])} | {ms(ref[name], 1)} | | | {ptxt} |")
                continue
            g = by.get(name)
            if g is None:
                lines.append(f"| {task} | {name} | 0 | not run | | | {ptxt} |")
                continue
            n = len(g["seeds"])
            lines.append(f"| {task} | {name} | {n} | {ms(g['rl'], 1)} | {ms(g['rl_progress'], 1)} | "
                         f"{sum(_beats(g, i) for i in range(n))} of {n} | {ptxt} |")
    runs = read_json(folder / "analysis" / "report.json")["runs"]
    lines += ["", "### Reward correlations (Table 2's layout; Pearson of predicted and true returns, mean +- sample "
              "std over seeds; the paper's beside it)", "",
              "| task | method | seeds | synthetic | paper | initial | paper | unseen (paper) | test-pair accuracy, "
              "entire / similar |", "|---|---|---|---|---|---|---|---|---|"]
    for task in tasks:
        for name in T2_ORDER:
            rs = [r for r in runs if r["task"] == task and (r.get("method") or r.get("objective")) == name]
            if not rs:
                continue
            p = PAPER_T2[task].get(name)
            ps = (f"{p[0]:.3f}", f"{p[1]:.3f}", f"not made here ({p[2]:.3f})") if p else ("-", "-", "-")
            acc = f"{ms([r['pref_acc_entire'] for r in rs], 3)} / {ms([r['pref_acc_similar'] for r in rs], 3)}"
            lines.append(f"| {task} | {name} | {len(rs)} | {ms([r['corr_synthetic'] for r in rs], 3)} | {ps[0]} | "
                         f"{ms([r['corr_initial'] for r in rs], 3)} | {ps[1]} | {ps[2]} | {acc} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m experiments.baselines", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folder", type=Path, help="a folder with returns.json and analysis/report.json")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    emit(tables(args.folder), args.out)


if __name__ == "__main__":
    main()
