"""How much of Figure 2's preference accuracy comes from how the test pairs are drawn?

The test pairs are drawn as the training pairs are: on tasks that end at a fall no two noise levels closer than
0.3 (D-REX's gap), and on HalfCheetah with the better snippet starting no earlier than the worse (the progress
prior). Per run this redraws the test pairs from the same held-out rollouts three ways and scores the run's own
reward (the one PPO optimised) on each: as the run drew them, without the gap, and without the gap and the prior.
Nothing is retrained or written into the runs.

    python -m experiments.pair_cues RUN... --out results/test-pair-cues.md
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from lerp.analysis.metrics import reward_metrics
from lerp.config import from_dict
from lerp.data.pairs import make_pairs
from lerp.io import read_json
from lerp.pipeline.runs import RunFolder
from lerp.pipeline.stages import learned_reward, load_demos, load_rollouts, pair_settings
from lerp.rewards.model import RewardModel

WAYS = {"as drawn": {}, "no gap": {"min_eta_gap": 0.0}, "no gap, no prior": {"min_eta_gap": 0.0,
                                                                           "progress_prior": False}}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m experiments.pair_cues", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--pairs", type=int, default=1200, help="test pairs per way")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    rows = []
    for root in args.runs:
        if not (root / "reward" / "DONE").exists() or not (root / "rollouts" / "heldout.npz").exists():
            continue
        cfg = from_dict(read_json(root / "config.json"))
        run = RunFolder(root, cfg.task, cfg.seed)
        held, demos = load_rollouts(run, "heldout"), load_demos(run)
        model = RewardModel.load(root / "reward")
        base = pair_settings(cfg.pairs, test=True)  # as the run drew its test pairs
        row = {"run": f"{root.parent.name}/{root.name}", "task": cfg.task, "gap": base["min_eta_gap"],
               "prior": base["progress_prior"]}
        for way, change in WAYS.items():
            pairs = make_pairs(held, args.pairs, rng=np.random.default_rng(cfg.seed), **{**base, **change})
            m = reward_metrics(model, held, pairs, demos, eta_floor=cfg.reward.eta_floor,
                               rl_reward=learned_reward(model, cfg))
            row[way] = {"entire": m["pref_acc_entire"], "similar": m["pref_acc_similar"]}
        rows.append(row)
        print(row["run"], {w: (round(row[w]["entire"], 3), round(row[w]["similar"], 3)) for w in WAYS}, flush=True)
    lines = ["# Figure 2's accuracy and how the test pairs are drawn", "",
             "Preference accuracy of each run's reward (the one PPO optimised) on test pairs redrawn from its held-out "
             f"rollouts ({args.pairs} per way, seeded): as the run drew them (its min eta gap and progress prior), "
             "with no gap (levels as close as they come), and with neither. `similar`: the sixth of pairs closest in "
             "log eta. Made by `python -m experiments.pair_cues`.", "",
             "| run | min gap / prior | " + " | ".join(f"{w}: entire / similar" for w in WAYS) + " |",
             "|---|---|" + "---|" * len(WAYS)]
    for r in rows:
        lines.append(f"| {r['run']} | {r['gap']} / {'on' if r['prior'] else 'off'} | " + " | ".join(
            f"{r[w]['entire']:.3f} / {r[w]['similar']:.3f}" for w in WAYS) + " |")
    for task in sorted({r["task"] for r in rows}):
        rs = [r for r in rows if r["task"] == task]
        lines.append(f"| **{task}, mean of {len(rs)}** | | " + " | ".join(
            f"{np.mean([r[w]['entire'] for r in rs]):.3f} / {np.mean([r[w]['similar'] for r in rs]):.3f}"
            for w in WAYS) + " |")
    args.out.write_text("\n".join(lines) + "\n")
    args.out.with_suffix(".json").write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
