"""Does a faster configuration learn as well? Two arms of LERP runs, and one stage redone in another precision.

    python -m experiments.perf_check arms --new FOLDER... --old FOLDER... --out results/perf-check
    python -m experiments.perf_check bf16 FLOAT32_RUNS BFLOAT16_RUNS [--out FILE.md]

``arms``: each arm is one or more folders of runs (a sweep folder, a results folder); runs are keyed by (task,
seed), a later folder never replacing an earlier one's run; quick-preset LERP runs only. Per task and arm: the
learned policy's return (stochastic, the deterministic mode beside it; mean +- sample std), episode length and
progress, how many seeds beat the demonstrations with their progress, the IQM of the demonstration-normalised
score with a 95% bootstrap interval, the probability that a run of the new arm beats one of the old (Mann-Whitney,
ties half) with its interval, and the median stage times. Writes OUT.md and OUT.json.

``bf16``: runs whose reward trained in float32 against the same runs with only the reward stage redone in
bfloat16 (``lerp run --until reward --reuse RUN --precision bfloat16``): per run both rewards' test-pair accuracy
and Pearson correlations (held-out noise rollouts, demonstrations), and the mean differences with their standard
errors. Reads each run's ``reward/metrics.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from experiments.common import beats, emit, ms, reports
from lerp.analysis.stats import improvement_interval, iqm, normalized, probability_of_improvement, stratified_bootstrap
from lerp.io import read_json

KEYS = ("pref_acc_entire", "corr_synthetic", "corr_initial")


def load(folders: list[str]) -> dict[tuple[str, int], dict[str, Any]]:
    runs: dict[tuple[str, int], dict[str, Any]] = {}
    for folder in folders:
        for r in reports([folder], "lerp"):
            if r.get("preset") == "quick":
                runs.setdefault((r["task"], int(r["seed"])), r)
    return runs


def summary(runs: list[dict[str, Any]], rng: np.random.Generator) -> dict[str, Any]:
    score = np.array([normalized(r["rl"]["mean"], r["random"]["mean"], r["demos"]["mean"]) for r in runs])
    lo, hi = stratified_bootstrap([score[np.isfinite(score)]], iqm, rng)
    timing = {k: float(np.median([r["timing"].get(k, 0.0) for r in runs])) for k in runs[0]["timing"]}
    return {"seeds": [int(r["seed"]) for r in runs], "return": [r["rl"]["mean"] for r in runs],
            "deterministic": [r["rl"]["other_mode"]["mean"] for r in runs],
            "demos": [r["demos"]["mean"] for r in runs], "length": [r["rl"]["mean_length"] for r in runs],
            "progress": [r["rl"]["mean_progress"] for r in runs], "beats_demos": sum(beats(r) for r in runs),
            "score": score.tolist(), "iqm": iqm(score[np.isfinite(score)]), "iqm_ci": [lo, hi],
            "median_timing": timing, "median_total": sum(timing.values())}


def arms(new_folders: list[str], old_folders: list[str], out: Path) -> str:
    new, old = load(new_folders), load(old_folders)
    rng = np.random.default_rng(0)
    result: dict[str, Any] = {"tasks": {}}
    lines = ["| task | arm | seeds | return (stochastic) | deterministic | length | progress (m) | beats demos "
             "| IQM normalised [95% CI] | median run (s) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for task in sorted({t for t, _ in new} | {t for t, _ in old}):
        both: dict[str, Any] = {}
        for arm, runs in (("new", new), ("old", old)):
            sel = [runs[k] for k in sorted(runs) if k[0] == task]
            if not sel:
                continue
            s = both[arm] = summary(sel, rng)
            lines.append(f"| {task} | {arm} | {len(sel)} | {ms(s['return'])} | {ms(s['deterministic'])} | "
                         f"{np.mean(s['length']):.0f} | {np.mean(s['progress']):.1f} | {s['beats_demos']}/{len(sel)} | "
                         f"{s['iqm']:.2f} [{s['iqm_ci'][0]:.2f}, {s['iqm_ci'][1]:.2f}] | {s['median_total']:.0f} |")
        if len(both) == 2:
            x, y = [np.array(both["new"]["score"])], [np.array(both["old"]["score"])]
            both["p_new_beats_old"] = probability_of_improvement(x, y)
            both["p_ci"] = list(improvement_interval(x, y, rng))
        result["tasks"][task] = both
    md = ["# A faster configuration against the old one, nine seeds per task", "",
          f"New: {' '.join(new_folders)}; old: {' '.join(old_folders)} (`python -m experiments.perf_check arms`). "
          "Returns: mean +- sample std over seeds; beats demos: above the demonstrations' mean with their progress.",
          "", *lines, ""]
    for task, both in result["tasks"].items():
        if "p_new_beats_old" in both:
            md.append(f"- {task}: P(new > old) = {both['p_new_beats_old']:.2f} "
                      f"[{both['p_ci'][0]:.2f}, {both['p_ci'][1]:.2f}] (0.5 = no difference)")
    md += ["", "Per seed (stochastic return, new / old):", "", "| task | seed | new | old |", "|---|---|---|---|"]
    for task in result["tasks"]:
        for seed in sorted({s for t, s in new if t == task} | {s for t, s in old if t == task}):
            a, b = new.get((task, seed)), old.get((task, seed))
            md.append(f"| {task} | {seed} | " + (f"{a['rl']['mean']:.0f}" if a else "-") + " | "
                      + (f"{b['rl']['mean']:.0f}" if b else "-") + " |")
    text = "\n".join(md) + "\n"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(result, indent=1))
    out.with_suffix(".md").write_text(text)
    return text


def bf16(f32_folder: Path, bf16_folder: Path) -> str:
    def metrics(folder: Path) -> dict[str, dict[str, Any]]:
        return {p.parent.parent.name: read_json(p) for p in sorted(folder.glob("*/reward/metrics.json"))}

    f32, b16 = metrics(f32_folder), metrics(bf16_folder)
    names = sorted(set(f32) & set(b16))
    lines = ["| run | " + " | ".join(f"{k} float32 / bfloat16" for k in KEYS) + " |", "|---|" + "---|" * len(KEYS)]
    diffs: dict[str, list[float]] = {k: [] for k in KEYS}
    for n in names:
        cells = []
        for k in KEYS:
            a, b = f32[n].get(k), b16[n].get(k)
            cells.append(f"{a:.3f} / {b:.3f}")
            if a is not None and b is not None and np.isfinite(a) and np.isfinite(b):
                diffs[k].append(b - a)
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    lines.append("")
    for k, d in diffs.items():
        arr = np.array(d)
        se = arr.std(ddof=1) / np.sqrt(len(arr)) if len(arr) > 1 else float("nan")
        lines.append(f"- {k}: bfloat16 - float32 = {arr.mean():+.3f} +- {se:.3f} (mean +- s.e., {len(arr)} runs)")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m experiments.perf_check", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    a = sub.add_parser("arms", help="two arms of LERP runs, nine seeds per task")
    a.add_argument("--new", nargs="+", required=True)
    a.add_argument("--old", nargs="+", required=True)
    a.add_argument("--out", type=Path, default=Path("results/perf-check"), help="OUT.md and OUT.json")
    b = sub.add_parser("bf16", help="the reward stage in float32 and bfloat16, run for run")
    b.add_argument("float32", type=Path, help="folder of the float32 runs")
    b.add_argument("bfloat16", type=Path, help="folder of the same runs, reward redone in bfloat16")
    b.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    if args.command == "arms":
        print(arms(args.new, args.old, args.out), end="")
    else:
        emit(bf16(args.float32, args.bfloat16), args.out)


if __name__ == "__main__":
    main()
