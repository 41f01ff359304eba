"""Would stopping PPO early, by a rule that reads no true reward, have kept a better policy? Offline, from what
each run already stored: the learned return of PPO's training episodes (``rollout/ep_rew_mean`` in the run's
TensorBoard log: the reward PPO optimised, before VecNormalize), the demonstrations' learned return under the
same reward (``results/learned_vs_demos.py``), and the learning curve's true-return evaluations
(``rl/curve.json``, every ``rl.curve_every`` steps; read only to score the rule).

Rule with margin m: keep the policy at the first curve point where the learner's learned return reaches the
demonstrations' plus m times their absolute value (a learner that earns far more of its reward than the
demonstrations did is, on HalfCheetah, more often exploiting it: ``results/predict_success.py``); a run that
never reaches it keeps its last point. Prints, per margin, how many runs then beat their demonstrations
(true return above their mean and forward progress at least theirs) against the last curve point.

    python results/stop_rule.py runs/hcepl/HalfCheetah-v5-lerp-? ...
"""

from __future__ import annotations

import glob
import json
import sys
from pathlib import Path

import numpy as np
from learned_vs_demos import demos_learned
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

MARGINS = (0.0, 0.1, 0.25, 0.5, 1.0)


def timeline(folder: Path) -> tuple[float, np.ndarray, np.ndarray, list[dict[str, float]], dict[str, float]]:
    d_learned = demos_learned(folder)[3]
    events = EventAccumulator(glob.glob(str(folder / "rl" / "tensorboard" / "**" / "events*"), recursive=True)[0])
    events.Reload()
    scalars = events.Scalars("rollout/ep_rew_mean")
    steps = np.asarray([e.step for e in scalars])
    learned = np.asarray([e.value for e in scalars])
    curve = json.loads((folder / "rl" / "curve.json").read_text())
    report = json.loads((folder / "report.json").read_text())
    return d_learned, steps, learned, curve, report["demos"]


def pick(d_learned: float, steps: np.ndarray, learned: np.ndarray, curve: list[dict[str, float]],
         margin: float) -> dict[str, float]:
    bar = d_learned + margin * abs(d_learned)
    for point in curve[1:]:
        seen = learned[steps <= point["timesteps"]]
        if len(seen) and seen[-1] >= bar:
            return point
    return curve[-1]


def main() -> None:
    counts = {m: 0 for m in MARGINS}
    last = 0
    gains: dict[float, list[float]] = {m: [] for m in MARGINS}
    print("| run | demos (m) | last curve point (m) | " + " | ".join(f"m={m}" for m in MARGINS) + " |")
    print("|---|---|---|" + "---|" * len(MARGINS))
    n = 0
    for folder in map(Path, sys.argv[1:]):
        if not (folder / "report.json").exists():
            continue
        d_learned, steps, learned, curve, demos = timeline(folder)
        n += 1

        def beats(p: dict[str, float], demos: dict[str, float] = demos) -> bool:
            return p["mean_return"] > demos["mean"] and p["mean_progress"] >= demos["mean_progress"]

        end = curve[-1]
        last += beats(end)
        cells = []
        for m in MARGINS:
            p = pick(d_learned, steps, learned, curve, m)
            counts[m] += beats(p)
            gains[m].append(p["mean_return"] - end["mean_return"])
            cells.append(f"{p['mean_return']:.0f} at {p['timesteps'] // 1000}k{' **b**' if beats(p) else ''}")
        print(f"| {folder} | {demos['mean']:.0f} ({demos['mean_progress']:.1f}) | {end['mean_return']:.0f} "
              f"({end['mean_progress']:.1f}){' **b**' if beats(end) else ''} | " + " | ".join(cells) + " |")
    print(f"\n{n} runs; beat their demonstrations at the last curve point: {last}")
    for m in MARGINS:
        g = np.asarray(gains[m])
        print(f"margin {m}: {counts[m]} beat; true return minus the last point's {g.mean():+.0f} "
              f"(median {np.median(g):+.0f})")


if __name__ == "__main__":
    main()
