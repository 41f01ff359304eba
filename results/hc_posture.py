"""HalfCheetah-v5 posture: which runs are upside down, the demonstrations, BC's noise-free rollouts and the learner.

HalfCheetah's observation holds the torso's pitch (``obs[1]``, the root hinge about y, 0 at a reset: upright); a
cheetah is upside down where cos(pitch) < 0. Per run: the fraction of steps (after the first 100, where every
episode is still turning over) upside down in the demonstrations, in BC's training rollouts at eta = 0 (or the
lowest level) and in the learner's episodes (replayed: 2 episodes of the stochastic policy, seed 123), beside the
learner's true return and whether it beats the demonstrations with their progress. Runs are grouped by seed
across folders (the base and its redraws) in the summary table.

    python results/hc_posture.py OUT.md RUN...     (e.g. runs/hcepl/* runs/hcdraw-*/*)
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from lerp.analysis.table import beats_with_progress
from lerp.data.rollouts import collect
from lerp.pipeline.runs import RunFolder
from lerp.pipeline.stages import load_demos, load_rollouts
from lerp.policies import PPOPolicy


def upside_down(trajs: list) -> float:
    """Fraction of the steps after the 100th with the torso upside down."""
    pitch = np.concatenate([t.obs[100:, 1] for t in trajs if len(t.obs) > 100] or [np.zeros(0)])
    return float(np.mean(np.cos(pitch) < 0)) if len(pitch) else float("nan")


def main() -> None:
    out, runs = Path(sys.argv[1]), [Path(p) for p in sys.argv[2:]]
    rows = []
    for run in runs:
        if not (run / "report.json").exists():
            continue
        r = json.loads((run / "report.json").read_text())
        rf = RunFolder(run, r["task"], r["seed"])
        rollouts = load_rollouts(rf)
        low = min(t.eta for t in rollouts)
        learner = collect(r["task"], PPOPolicy.load(run / "rl", deterministic=False), 2, seed=123, max_steps=1000)
        rows.append({"run": str(run), "seed": r["seed"], "demos": upside_down(load_demos(rf)),
                     "bc0": upside_down([t for t in rollouts if t.eta == low]),
                     "learner": upside_down(learner), "return": r["rl"]["mean"],
                     "progress": r["rl"]["mean_progress"], "beats": beats_with_progress(r)})
    lines = ["| run | seed | demonstrations upside down | BC's eta-0 rollouts upside down | learner upside down | "
             "learner return, m | beats |", "|---|---|---|---|---|---|---|"]
    lines += [f"| {w['run']} | {w['seed']} | {w['demos']:.2f} | {w['bc0']:.2f} | {w['learner']:.2f} | "
              f"{w['return']:.0f}, {w['progress']:.1f} | {'yes' if w['beats'] else 'no'} |" for w in rows]
    by_seed: dict[int, list[dict]] = defaultdict(list)
    for w in rows:
        by_seed[w["seed"]].append(w)
    lines += ["", "| seed | demonstrations upside down | BC's eta-0 rollouts upside down | runs | beat | "
              "learners upside down among those that beat / that do not |", "|---|---|---|---|---|---|"]
    for seed, ws in sorted(by_seed.items()):
        won = [w["learner"] for w in ws if w["beats"]]
        lost = [w["learner"] for w in ws if not w["beats"]]
        fmt = lambda xs: f"{np.mean(xs):.2f}" if xs else "-"  # noqa: E731
        lines.append(f"| {seed} | {ws[0]['demos']:.2f} | {ws[0]['bc0']:.2f} | {len(ws)} | {len(won)} | "
                     f"{fmt(won)} / {fmt(lost)} |")
    won_all = [w["learner"] for w in rows if w["beats"]]
    lost_all = [w["learner"] for w in rows if not w["beats"]]
    lines += ["", f"All runs: {len(rows)}; learners upside down (mean fraction of steps) among the {len(won_all)} that "
              f"beat: {np.mean(won_all) if won_all else float('nan'):.2f}; among the {len(lost_all)} that do not: "
              f"{np.mean(lost_all) if lost_all else float('nan'):.2f}."]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
