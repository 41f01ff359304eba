"""Why do seeds fail? One line per run: what the demonstrator, BC, the reward and PPO did.

    python -m experiments.diagnose RUNS... [--method lerp] --out results/robustness-diagnosis.md

Per run: the demonstrations' return and progress, BC's, the reward's test-pair accuracy and its correlation with
the true return on the held-out noise rollouts (``corr_synthetic``) and on the demonstrations (``corr_initial``),
the learning curve's return at 1/3, 2/3 and the end of PPO, the final return (stochastic and deterministic),
length and progress, whether it beats the demonstrations with their progress, and for a run that does not, the
first stage that looks wrong. Writes OUT (markdown) and OUT with .json; reads the runs' reports only.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from experiments.common import beats, reports


def first_suspect(r: dict[str, Any]) -> str:
    demos, bc, rw = r["demos"], r["bc"], r.get("reward") or {}
    if bc["mean"] < 0.5 * demos["mean"]:
        return "BC (far below the demonstrations: its noise rollouts rank little)"
    if rw.get("corr_synthetic", 1.0) < 0.8:
        return "reward (ranks the held-out noise rollouts poorly)"
    if r["rl"]["mean_length"] < 0.5 * demos["mean_length"]:
        return "reward offset (the learner ends its episodes early)"
    rets = [p["mean_return"] for p in r.get("curve") or []]
    if len(rets) >= 3 and rets[-1] > max(rets[:-1]) + 0.05 * abs(rets[-1]):
        return "PPO budget (the curve still rises at the end)"
    return "reward extrapolation (the curve has plateaued below the demonstrations)"


def diagnose(folders: list[str], method: str) -> tuple[str, list[dict[str, Any]]]:
    runs = reports(folders, method)
    lines = [f"# Why seeds fail: {method}, {len(runs)} runs", "",
             f"`python -m experiments.diagnose {' '.join(folders)} --method {method}`", "",
             "| task | seed | demos (m) | BC | acc | corr syn | corr demos | curve 1/3, 2/3 | final (det) | length | "
             "progress | beats | first suspect |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    out = []
    for r in runs:
        rw, rl, demos = r.get("reward") or {}, r["rl"], r["demos"]
        ok = beats(r)
        rets = [p["mean_return"] for p in r.get("curve") or []]
        thirds = [rets[len(rets) // 3], rets[2 * len(rets) // 3]] if len(rets) >= 3 else []
        suspect = "" if ok else first_suspect(r)
        lines.append(f"| {r['task']} | {r['seed']} | {demos['mean']:.0f} ({demos['mean_progress']:.1f}) | "
                     f"{r['bc']['mean']:.0f} | {rw.get('pref_acc_entire', float('nan')):.3f} | "
                     f"{rw.get('corr_synthetic', float('nan')):.2f} | {rw.get('corr_initial', float('nan')):.2f} | "
                     f"{', '.join(f'{x:.0f}' for x in thirds)} | {rl['mean']:.0f} ({rl['other_mode']['mean']:.0f}) | "
                     f"{rl['mean_length']:.0f} | {rl['mean_progress']:.1f} | {'yes' if ok else 'no'} | {suspect} |")
        out.append({"task": r["task"], "seed": r["seed"], "beats": ok, "suspect": suspect, "return": rl["mean"],
                    "demos": demos["mean"], "bc": r["bc"]["mean"], "corr_synthetic": rw.get("corr_synthetic"),
                    "corr_initial": rw.get("corr_initial")})
    lines.append("")
    for task in sorted({o["task"] for o in out}):
        sel = [o for o in out if o["task"] == task]
        corr = np.corrcoef([o["bc"] for o in sel], [o["return"] for o in sel])[0, 1]
        lines.append(f"- {task}: beats the demonstrations on {sum(o['beats'] for o in sel)} of {len(sel)} seeds; "
                     f"corr(BC return, learner return) {corr:.2f}")
    return "\n".join(lines) + "\n", out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m experiments.diagnose", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folders", nargs="+")
    ap.add_argument("--method", default="lerp")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    text, rows = diagnose(args.folders, args.method)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    args.out.with_suffix(".json").write_text(json.dumps(rows, indent=1))
    print(text, end="")


if __name__ == "__main__":
    main()
