"""Does the faster configuration learn as well? Nine seeds per task of each arm, from their report.json files.

    python results/perf_check.py --new sweeps/perf-new --old sweeps/perf-old results/mujoco-quick \
        --out results/perf-check

Each arm is one or more folders searched for ``report.json`` (a sweep folder, a results folder); runs are
keyed by (task, seed), a later folder never replacing an earlier one's run. Per task and arm: the learned
policy's return (stochastic, the reference protocol, with the deterministic mode beside it), episode length
and forward progress, how many seeds beat the demonstrations' mean (return and progress), the IQM of the
demonstration-normalised score with a 95% bootstrap interval, the probability that a run of the new arm
beats one of the old (Mann-Whitney, ties half) with its interval, and the median stage times. Markdown
and JSON.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from lerp.analysis.stats import improvement_interval, iqm, normalized, probability_of_improvement, stratified_bootstrap


def load(folders: list[str]) -> dict[tuple[str, int], dict]:
    runs: dict[tuple[str, int], dict] = {}
    for folder in folders:
        for path in sorted(Path(folder).rglob("report.json")):
            r = json.loads(path.read_text())
            if r.get("method", r.get("objective")) != "lerp" or r.get("preset") != "quick":
                continue
            runs.setdefault((r["task"], int(r["seed"])), r)
    return runs


def summary(runs: list[dict], rng: np.random.Generator) -> dict:
    ret = np.array([r["rl"]["mean"] for r in runs])
    det = np.array([r["rl"]["other_mode"]["mean"] for r in runs])
    demos = np.array([r["demos"]["mean"] for r in runs])
    prog = np.array([r["rl"]["mean_progress"] for r in runs])
    demo_prog = np.array([r["demos"]["mean_progress"] for r in runs])
    score = np.array([normalized(r["rl"]["mean"], r["random"]["mean"], r["demos"]["mean"]) for r in runs])
    lo, hi = stratified_bootstrap([score], iqm, rng)
    timing = {k: float(np.median([r["timing"].get(k, 0.0) for r in runs])) for k in runs[0]["timing"]}
    return {"seeds": [int(r["seed"]) for r in runs], "return": ret.tolist(), "deterministic": det.tolist(),
            "demos": demos.tolist(), "length": [r["rl"]["mean_length"] for r in runs], "progress": prog.tolist(),
            "beats_demos": int(np.sum((ret > demos) & (prog >= demo_prog))), "score": score.tolist(),
            "iqm": iqm(score), "iqm_ci": [lo, hi], "median_timing": timing, "median_total": sum(timing.values())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--new", nargs="+", required=True)
    ap.add_argument("--old", nargs="+", required=True)
    ap.add_argument("--out", default="results/perf-check")
    args = ap.parse_args()
    new, old = load(args.new), load(args.old)
    rng = np.random.default_rng(0)
    out: dict = {"tasks": {}}
    lines = ["| task | arm | seeds | return (stochastic) | deterministic | length | progress (m) | beats demos "
             "| IQM normalised [95% CI] | median run (s) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for task in sorted({t for t, _ in new} | {t for t, _ in old}):
        both = {}
        for arm, runs in (("new", new), ("old", old)):
            sel = [runs[k] for k in sorted(runs) if k[0] == task]
            if not sel:
                continue
            s = both[arm] = summary(sel, rng)
            ret, det = np.array(s["return"]), np.array(s["deterministic"])
            lines.append(f"| {task} | {arm} | {len(sel)} | {ret.mean():.0f} +- {ret.std():.0f} | "
                         f"{det.mean():.0f} +- {det.std():.0f} | {np.mean(s['length']):.0f} | "
                         f"{np.mean(s['progress']):.1f} | {s['beats_demos']}/{len(sel)} | "
                         f"{s['iqm']:.2f} [{s['iqm_ci'][0]:.2f}, {s['iqm_ci'][1]:.2f}] | {s['median_total']:.0f} |")
        if len(both) == 2:
            x, y = [np.array(both["new"]["score"])], [np.array(both["old"]["score"])]
            both["p_new_beats_old"] = probability_of_improvement(x, y)
            both["p_ci"] = list(improvement_interval(x, y, rng))
        out["tasks"][task] = both
    md = ["# Faster configuration against the old one, nine seeds per task", "",
          f"New: {' '.join(args.new)}; old: {' '.join(args.old)} (`python results/perf_check.py`).", "", *lines, ""]
    for task, both in out["tasks"].items():
        if "p_new_beats_old" in both:
            md.append(f"- {task}: P(new > old) = {both['p_new_beats_old']:.2f} "
                      f"[{both['p_ci'][0]:.2f}, {both['p_ci'][1]:.2f}] (0.5 = no difference)")
    md += ["", "Per seed (stochastic return, new / old):", "", "| task | seed | new | old |", "|---|---|---|---|"]
    for task in out["tasks"]:
        for seed in sorted({s for t, s in new if t == task} | {s for t, s in old if t == task}):
            a, b = new.get((task, seed)), old.get((task, seed))
            md.append(f"| {task} | {seed} | {a['rl']['mean']:.0f} |" if a else f"| {task} | {seed} | - |")
            md[-1] += f" {b['rl']['mean']:.0f} |" if b else " - |"
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out + ".json").write_text(json.dumps(out, indent=1))
    Path(args.out + ".md").write_text("\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
