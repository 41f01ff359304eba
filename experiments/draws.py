"""How much of a run's outcome is chance: the same configuration with the reward's or PPO's random numbers
redrawn (``--reward-draw N``, ``--rl-draw N``), and a lever measured against several draws of its base.

    python -m experiments.draws variance --base BASE --reward DRAW... --rl DRAW... [--task T] [--out FILE.md]
    python -m experiments.draws lever --draws BASE DRAW... --lever LEVER [--task T] [--out FILE.md]

Each argument is a folder of runs (or a run folder). ``variance``: per seed the learner's return under every draw
(**b**: beats the demonstrations with their progress), how often a redraw flips that verdict, the spread within a
seed (reward redrawn, PPO redrawn) beside the spread between seeds, and each redraw's paired difference to the
base, the null interval a lever's must clear. ``lever``: per seed the lever's return minus the mean of the base's
draws of that seed, with a 95% bootstrap interval over the seeds. Nothing is rerun.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from experiments.common import beats, by_seed, emit, paired_interval, reports


def _arm(folder: str | Path, task: str, method: str) -> dict[int, tuple[float, bool]]:
    return {seed: (float(r["rl"]["mean"]), beats(r))
            for (_, seed), r in by_seed(reports([folder], method, task)).items()}


def variance(base: str, reward: list[str], rl: list[str], task: str, method: str) -> str:
    arms = [("base", base)] + [(f"reward {Path(d).name}", d) for d in reward] + [(f"PPO {Path(d).name}", d) for d in rl]
    got = {name: _arm(folder, task, method) for name, folder in arms}
    seeds = sorted({s for a in got.values() for s in a})
    table = {s: {name: got[name][s] for name, _ in arms if s in got[name]} for s in seeds}
    lines = ["| seed | " + " | ".join(name for name, _ in arms) + " |", "|---|" + "---|" * len(arms)]
    for s in seeds:
        row = table[s]
        cells = [f"{row[n][0]:.0f}{' **b**' if row[n][1] else ''}" if n in row else "" for n, _ in arms]
        lines.append(f"| {s} | " + " | ".join(cells) + " |")

    def spread(kind: str) -> tuple[list[float], int, int]:
        """Within-seed sample std over the base and the ``kind`` redraws, verdict flips, redraws."""
        stds, flips, pairs = [], 0, 0
        for row in table.values():
            names = ["base"] + [n for n, _ in arms if n.startswith(kind)]
            runs = [row[n] for n in names if n in row]
            if len(runs) < 2 or "base" not in row:
                continue
            stds.append(float(np.std([g[0] for g in runs], ddof=1)))
            for g in runs[1:]:
                pairs += 1
                flips += g[1] != row["base"][1]
        return stds, flips, pairs

    base_runs = [row["base"] for row in table.values() if "base" in row]
    lines += ["", f"between seeds (base runs): std {np.std([g[0] for g in base_runs], ddof=1):.0f} over "
              f"{len(base_runs)} seeds; {sum(g[1] for g in base_runs)} beat"]
    for name, _ in arms[1:]:  # each redraw as if it were a lever: the null a lever's interval must clear
        diffs = [row[name][0] - row["base"][0] for row in table.values() if name in row and "base" in row]
        if len(diffs) < 2:
            continue
        low, high = paired_interval(diffs)
        lines.append(f"{name} minus base, paired over {len(diffs)} seeds: {np.mean(diffs):+.0f} "
                     f"[{low:+.0f}, {high:+.0f}]")
    every = [g for row in table.values() for g in row.values()]
    lines.append(f"every draw of the base's config pooled: {len(every)} runs, mean "
                 f"{np.mean([g[0] for g in every]):.0f}, {sum(g[1] for g in every)} beat "
                 f"({np.mean([g[1] for g in every]):.0%})")
    for kind, label in (("reward", "reward redrawn"), ("PPO", "PPO redrawn")):
        stds, flips, pairs = spread(kind)
        if not stds:
            continue
        counts = [sum(row[n][1] for row in table.values() if n in row) for n, _ in arms if n.startswith(kind)]
        lines.append(f"{label}: within-seed std {np.mean(stds):.0f} (mean over {len(stds)} seeds; median "
                     f"{np.median(stds):.0f}); the verdict flips in {flips} of {pairs} redraws; seeds that beat per "
                     f"redraw: {', '.join(map(str, counts))}")
    lines += ["", "Returns: stochastic evaluation; **b**: beats the demonstrations' mean with at least their progress; "
              "std: sample std (n - 1); intervals: 95% percentile bootstrap over the seeds."]
    return "\n".join(lines) + "\n"


def against_draws(draws: list[str], lever: str, task: str, method: str) -> str:
    arms = [by_seed(reports([d], method, task)) for d in draws]
    lev = by_seed(reports([lever], method, task))
    diffs: list[float] = []
    lever_beats: list[bool] = []
    draw_beats: list[bool] = []
    lines = [f"| seed | base, {len(draws)} draws: mean return (beat) | {Path(lever).name} | "
             "lever minus the draws' mean |", "|---|---|---|---|"]
    for key in sorted(lev):
        base = [a[key] for a in arms if key in a]
        if not base:
            continue
        r: dict[str, Any] = lev[key]
        m = float(np.mean([b["rl"]["mean"] for b in base]))
        diffs.append(r["rl"]["mean"] - m)
        lever_beats.append(beats(r))
        draw_beats += [beats(b) for b in base]
        lines.append(f"| {key[1]} | {m:.0f} ({sum(beats(b) for b in base)} of {len(base)}) | {r['rl']['mean']:.0f} "
                     f"({'beats' if beats(r) else 'no'}) | {diffs[-1]:+.0f} |")
    low, high = paired_interval(diffs)
    lines += ["", f"Mean over seeds of (lever minus the base draws' mean): {np.mean(diffs):+.0f} "
              f"[{low:+.0f}, {high:+.0f}] (95% bootstrap over the {len(diffs)} seeds); beat (return and progress): "
              f"lever {sum(lever_beats)} of {len(diffs)}, base draws {100 * np.mean(draw_beats):.0f}% of "
              f"{len(draw_beats)}."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m experiments.draws", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    v = sub.add_parser("variance", help="the base redrawn: spread within and between seeds, verdict flips")
    v.add_argument("--base", required=True, help="folder of the base runs (draw 0 of both)")
    v.add_argument("--reward", nargs="*", default=[], help="folders of runs with the reward redrawn")
    v.add_argument("--rl", nargs="*", default=[], help="folders of runs with PPO redrawn")
    lv = sub.add_parser("lever", help="a lever against the mean of its base's draws, seed by seed")
    lv.add_argument("--draws", nargs="+", required=True, help="folders of the base and its redraws")
    lv.add_argument("--lever", required=True, help="folder of the lever's runs")
    for p in (v, lv):
        p.add_argument("--task", default="HalfCheetah-v5")
        p.add_argument("--method", default="lerp")
        p.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    if args.command == "variance":
        text = variance(args.base, args.reward, args.rl, args.task, args.method)
    else:
        text = against_draws(args.draws, args.lever, args.task, args.method)
    emit(text, args.out)


if __name__ == "__main__":
    main()
