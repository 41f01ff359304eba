"""``lerp table``: Table 1 (returns over trials), Figure 1 (learning curves) and aggregates over tasks.

Reads every run's ``report.json`` (a sweep folder's ``runs/``, or run folders named one by one) and writes

* ``table1.md`` / ``table1.json``: per task the demonstrations' mean and best, BC and random, and per
  method Avg. and Stdev. over trials (the paper's layout), with the number of trials and how many beat
  the demonstrations' mean; the policy mode of the evaluation is stated;
* ``figure1.png``: ground-truth return against PPO steps, mean and a band of one standard deviation over
  trials per method, one panel per task, the demonstrations' mean and best as lines;
* aggregates over tasks (in ``table1.md``, ``aggregates.png``): IQM of demonstration-normalised scores
  with 95% stratified-bootstrap intervals, the probability that one method beats another, and the paper's
  "average increase" over the demonstrations' mean and best (mean over tasks of (R - D) / |D|).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lerp.analysis import stats  # noqa: E402
from lerp.analysis.summary import load_reports  # noqa: E402
from lerp.errors import LerpError  # noqa: E402
from lerp.io import write_json  # noqa: E402


def find_runs(paths: Sequence[str | Path]) -> list[Path]:
    """Run folders: each path a run folder, or a folder (a sweep's ``runs/`` or above) holding some."""
    out: list[Path] = []
    for p in map(Path, paths):
        if (p / "report.json").exists():
            out.append(p)
        elif p.is_dir():
            out += sorted(r.parent for r in p.glob("runs/*/report.json")) or \
                sorted(r.parent for r in p.glob("*/report.json"))
        else:
            raise LerpError(f"no such run or sweep folder: {p}")
    if not out:
        raise LerpError(f"no run reports under {', '.join(map(str, paths))}")
    return out


def _ms(v: list[float]) -> tuple[float, float]:
    a = np.array(v, float)
    return (float(a.mean()), float(a.std())) if len(a) else (float("nan"), float("nan"))


def beats_with_progress(r: dict[str, Any]) -> bool:
    """Above the demonstrations' mean return *and* at least their forward progress (issue 11's criterion: a
    higher return earned by standing until the time limit does not count). Where a run has no progress
    measure, the return alone."""
    prog, dprog = r["rl"].get("mean_progress"), r["demos"].get("mean_progress")
    above = bool(r["rl"]["mean"] > r["demos"]["mean"])
    if prog is None or dprog is None or not (np.isfinite(prog) and np.isfinite(dprog)):
        return above
    return above and bool(prog >= dprog)


def build(reports: list[dict[str, Any]], seed: int = 0, reps: int = 2000) -> dict[str, Any]:
    by: dict[str, dict[str, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for r in reports:
        if r.get("rl") and r.get("demos") and r.get("random"):
            by[r["task"]][r.get("method") or r["objective"]].append(r)
    if not by:
        raise LerpError("no finished runs (with an evaluated policy) among the reports")
    tasks = sorted(by)
    methods = sorted({m for t in tasks for m in by[t]})
    rows = []
    for t in tasks:
        everything = [r for m in by[t] for r in by[t][m]]
        row: dict[str, Any] = {"task": t, "demos_mean": _ms([r["demos"]["mean"] for r in everything])[0],
                               "demos_best": _ms([r["demos"]["best"] for r in everything])[0],
                               "bc": _ms([r["bc"]["mean"] for r in everything]),
                               "random": _ms([r["random"]["mean"] for r in everything])[0],
                               "demos_progress": _ms([r["demos"].get("mean_progress", np.nan) for r in everything])[0],
                               "methods": {}}
        for m in methods:
            rs = by[t].get(m, [])
            rets = [r["rl"]["mean"] for r in rs]
            row["methods"][m] = {"avg": _ms(rets)[0], "stdev": _ms(rets)[1], "trials": len(rs),
                                 "seeds": [r["seed"] for r in rs], "returns": rets,
                                 "beats_demos": sum(r["rl"]["mean"] > r["demos"]["mean"] for r in rs),
                                 "beats_with_progress": sum(beats_with_progress(r) for r in rs),
                                 "progress": _ms([r["rl"].get("mean_progress") or np.nan for r in rs])[0],
                                 "normalized": [stats.normalized(r["rl"]["mean"], r["random"]["mean"],
                                                                 r["demos"]["mean"]) for r in rs]}
        rows.append(row)
    rng = np.random.default_rng(seed)
    agg: dict[str, Any] = {}
    for m in methods:
        per_task = [np.array(row["methods"][m]["normalized"]) for row in rows if row["methods"][m]["trials"]]
        if not per_task:
            continue
        allv = np.concatenate(per_task)
        lo, hi = stats.stratified_bootstrap(per_task, stats.iqm, rng, reps)
        inc_mean = [(row["methods"][m]["avg"] - row["demos_mean"]) / abs(row["demos_mean"]) for row in rows
                    if row["methods"][m]["trials"]]
        inc_best = [(row["methods"][m]["avg"] - row["demos_best"]) / abs(row["demos_best"]) for row in rows
                    if row["methods"][m]["trials"]]
        agg[m] = {"iqm": stats.iqm(allv), "iqm_ci": [lo, hi], "mean_normalized": float(np.mean(allv)),
                  "tasks": len(per_task), "runs": int(len(allv)),
                  "increase_over_demos_mean": float(np.mean(inc_mean)),
                  "increase_over_demos_best": float(np.mean(inc_best))}
    pairs = {}
    for a in methods:
        for b in methods:
            if a == b:
                continue
            common = [row for row in rows if row["methods"][a]["trials"] and row["methods"][b]["trials"]]
            if not common:
                continue
            xs = [np.array(row["methods"][a]["normalized"]) for row in common]
            ys = [np.array(row["methods"][b]["normalized"]) for row in common]
            pairs[f"{a}>{b}"] = {"p": stats.probability_of_improvement(xs, ys),
                                 "ci": list(stats.improvement_interval(xs, ys, rng, reps)), "tasks": len(common)}
    modes = {r["rl"].get("policy_mode") for r in reports if r.get("rl")}
    return {"tasks": tasks, "methods": methods, "rows": rows, "aggregates": agg, "improvement": pairs,
            "policy_mode": modes.pop() if len(modes) == 1 else "mixed"}


def markdown(t: dict[str, Any]) -> str:
    ms = t["methods"]
    lines = ["# Table 1: returns over trials", "",
             f"Ground-truth return of PPO on each method's learned reward, {t['policy_mode']} policy; Avg. and "
             "Stdev. over trials (seeds), the mean progress (the task's progress measure) beside it; "
             "`trials (beats / with progress)`: trials, those above the demonstrations' mean return, and those "
             "above it with at least the demonstrations' progress.", "",
             "| task | demos mean | demos best | demos progress | BC | random | " + " | ".join(
                 f"{m} Avg. | {m} Stdev. | {m} progress | {m} trials (beats / with progress)" for m in ms) + " |",
             "|---|---|---|---|---|---|" + "---|---|---|---|" * len(ms)]
    for row in t["rows"]:
        cells = []
        for m in ms:
            c = row["methods"][m]
            cells += ([f"{c['avg']:.1f}", f"{c['stdev']:.1f}", f"{c['progress']:.1f}",
                       f"{c['trials']} ({c['beats_demos']} / {c['beats_with_progress']})"]
                      if c["trials"] else ["", "", "", "0"])
        lines.append(f"| {row['task']} | {row['demos_mean']:.1f} | {row['demos_best']:.1f} | "
                     f"{row['demos_progress']:.1f} | {row['bc'][0]:.1f} | "
                     f"{row['random']:.1f} | " + " | ".join(cells) + " |")
    lines += ["", "## Aggregates over tasks", "",
              "Demonstration-normalised score (R - random) / (demos - random) per run. IQM with a 95% stratified "
              "bootstrap interval; the paper's average increase over the demonstrations' mean and best "
              "(mean over tasks of (Avg. - D) / |D|).", "",
              "| method | tasks | runs | IQM | 95% CI | mean | increase over demos mean | over demos best |",
              "|---|---|---|---|---|---|---|---|"]
    for m, a in t["aggregates"].items():
        lines.append(f"| {m} | {a['tasks']} | {a['runs']} | {a['iqm']:.2f} | [{a['iqm_ci'][0]:.2f}, "
                     f"{a['iqm_ci'][1]:.2f}] | {a['mean_normalized']:.2f} | "
                     f"{100 * a['increase_over_demos_mean']:.0f}% | {100 * a['increase_over_demos_best']:.0f}% |")
    if t["improvement"]:
        lines += ["", "Probability of improvement P(X > Y) (per task over pairs of runs, averaged over tasks; "
                  "95% stratified bootstrap interval):", "", "| X > Y | P | 95% CI | tasks |", "|---|---|---|---|"]
        lines += [f"| {k.replace('>', ' > ')} | {v['p']:.2f} | [{v['ci'][0]:.2f}, {v['ci'][1]:.2f}] | {v['tasks']} |"
                  for k, v in t["improvement"].items()]
    lines += ["", "Figures: `figure1.png` (learning curves, mean +- std over trials), `aggregates.png` (IQM)."]
    return "\n".join(lines) + "\n"


def figure1(reports: list[dict[str, Any]], t: dict[str, Any], path: Path) -> None:
    tasks = t["tasks"]
    cols = min(3, len(tasks))
    rows = int(np.ceil(len(tasks) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 3.6 * rows), squeeze=False)
    for ax, task in zip(axes.flat, tasks, strict=False):
        row = next(r for r in t["rows"] if r["task"] == task)
        for m in t["methods"]:
            curves = [r["curve"] for r in reports if r["task"] == task and (r.get("method") or r["objective"]) == m
                      and r.get("curve")]
            if not curves:
                continue
            n = min(len(c) for c in curves)
            xs = np.array([p["timesteps"] for p in curves[0][:n]])
            ys = np.array([[p["mean_return"] for p in c[:n]] for c in curves])
            mean, std = ys.mean(0), ys.std(0)
            ax.plot(xs, mean, label=f"{m} ({len(curves)})")
            ax.fill_between(xs, mean - std, mean + std, alpha=0.2)
        ax.axhline(row["demos_mean"], color="k", ls="--", lw=1, label="demos mean")
        ax.axhline(row["demos_best"], color="gray", ls=":", lw=1, label="demos best")
        ax.set_title(task, fontsize=10)
        ax.set_xlabel("PPO steps")
        ax.set_ylabel("ground-truth return")
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(tasks):]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def aggregates_plot(t: dict[str, Any], path: Path) -> None:
    agg = t["aggregates"]
    names = list(agg)
    fig, ax = plt.subplots(figsize=(max(4, 1.2 * len(names)), 3.5))
    vals = [agg[m]["iqm"] for m in names]
    err = np.array([[agg[m]["iqm"] - agg[m]["iqm_ci"][0] for m in names],
                    [agg[m]["iqm_ci"][1] - agg[m]["iqm"] for m in names]])
    ax.bar(names, vals, yerr=err, capsize=4)
    ax.axhline(1.0, color="k", ls="--", lw=1, label="demonstrations")
    ax.axhline(0.0, color="gray", ls=":", lw=1, label="random")
    ax.set_ylabel("IQM of normalised score")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_table(paths: Sequence[str | Path], out: Path, seed: int = 0, reps: int = 2000) -> dict[str, Any]:
    reports = load_reports(find_runs(paths))
    t = build(reports, seed, reps)
    out.mkdir(parents=True, exist_ok=True)
    (out / "table1.md").write_text(markdown(t))
    write_json(out / "table1.json", t)
    figure1(reports, t, out / "figure1.png")
    aggregates_plot(t, out / "aggregates.png")
    return t
