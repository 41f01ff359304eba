"""Why do seeds fail? One line per run of a sweep: what the demonstrator, BC, the reward and PPO did.

    python results/diagnose_seeds.py sweeps/perf-new/runs --method lerp --out results/robustness-diagnosis.md

Per run: the demonstrations' return and progress, BC's (eta = 0 of the noise rollouts is BC itself), the
reward's test-pair accuracy and its correlation with the true return on the held-out noise rollouts
(``corr_synthetic``) and on the demonstrations (``corr_initial``), the learning curve's return at 1/3,
2/3 and the end of PPO, the final return (stochastic and deterministic), length and progress, and a
verdict: beats the demonstrations (return and progress) or not, and the first stage that looks wrong.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def first_suspect(r: dict, curve: list[dict]) -> str:
    demos, bc, rw = r["demos"], r["bc"], r["reward"] or {}
    if bc["mean"] < 0.5 * demos["mean"]:
        return "BC (far below the demonstrations: its noise rollouts rank little)"
    if rw.get("corr_synthetic", 1.0) < 0.8:
        return "reward (ranks the held-out noise rollouts poorly)"
    if r["rl"]["mean_length"] < 0.5 * demos["mean_length"]:
        return "reward offset (the learner ends its episodes early)"
    rets = [p["mean_return"] for p in curve]
    if len(rets) >= 3 and rets[-1] > max(rets[:-1]) + 0.05 * abs(rets[-1]):
        return "PPO budget (the curve still rises at the end)"
    return "reward extrapolation (the curve has plateaued below the demonstrations)"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("folders", nargs="+")
    ap.add_argument("--method", default="lerp")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    reports = []
    for folder in args.folders:
        for path in sorted(Path(folder).rglob("report.json")):
            r = json.loads(path.read_text())
            if r.get("method") == args.method and r.get("rl"):
                curve = json.loads((path.parent / "rl" / "curve.json").read_text())
                reports.append((r, curve))
    lines = [f"# Why seeds fail: {args.method}, {len(reports)} runs", "",
             f"`python results/diagnose_seeds.py {' '.join(args.folders)} --method {args.method}`", "",
             "| task | seed | demos (m) | BC | acc | corr syn | corr demos | curve 1/3, 2/3 | final (det) | length | "
             "progress | beats | first suspect |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    out = []
    for r, curve in sorted(reports, key=lambda x: (x[0]["task"], x[0]["seed"])):
        rw, rl, demos = r["reward"] or {}, r["rl"], r["demos"]
        beats = rl["mean"] > demos["mean"] and rl["mean_progress"] >= demos["mean_progress"]
        rets = [p["mean_return"] for p in curve]
        thirds = [rets[len(rets) // 3], rets[2 * len(rets) // 3]] if len(rets) >= 3 else []
        suspect = "" if beats else first_suspect(r, curve)
        lines.append(f"| {r['task']} | {r['seed']} | {demos['mean']:.0f} ({demos['mean_progress']:.1f}) | "
                     f"{r['bc']['mean']:.0f} | {rw.get('pref_acc_entire', float('nan')):.3f} | "
                     f"{rw.get('corr_synthetic', float('nan')):.2f} | {rw.get('corr_initial', float('nan')):.2f} | "
                     f"{', '.join(f'{x:.0f}' for x in thirds)} | {rl['mean']:.0f} ({rl['other_mode']['mean']:.0f}) | "
                     f"{rl['mean_length']:.0f} | {rl['mean_progress']:.1f} | {'yes' if beats else 'no'} | {suspect} |")
        out.append({"task": r["task"], "seed": r["seed"], "beats": bool(beats), "suspect": suspect,
                    "return": rl["mean"], "demos": demos["mean"], "bc": r["bc"]["mean"],
                    "corr_synthetic": rw.get("corr_synthetic"), "corr_initial": rw.get("corr_initial")})
    lines.append("")
    for task in sorted({o["task"] for o in out}):
        sel = [o for o in out if o["task"] == task]
        corr = np.corrcoef([o["bc"] for o in sel], [o["return"] for o in sel])[0, 1]
        lines.append(f"- {task}: beats the demonstrations on {sum(o['beats'] for o in sel)} of {len(sel)} seeds; "
                     f"corr(BC return, learner return) {corr:.2f}")
    Path(args.out).write_text("\n".join(lines) + "\n")
    Path(args.out).with_suffix(".json").write_text(json.dumps(out, indent=1))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
