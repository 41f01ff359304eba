"""Issue 11's goal 3: LERP at the paper preset (10M PPO steps on the learned reward), against the paper's Table 1.

Per run: the demonstrations (mean, best, forward progress), BC, random, the learner (stochastic evaluation over
20 episodes, the deterministic mode beside it, episode length and forward progress), the best point of its
learning curve, the paper's LERP return and the distance to it, the stage times; one figure with every run's
learning curve beside its demonstrations and the paper's number (a run still in its learner: its curve so
far, from its last snapshot). Copies each report under OUT/runs/.

    python results/paper_preset.py OUT RUN...     (e.g. results/paper-preset runs/paper/*-lerp-*)
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from lerp.analysis.stats import format_mean_std, mean_std  # noqa: E402
from lerp.analysis.table import beats_with_progress  # noqa: E402

# the paper's Table 1, LERP, mean +- std over nine trials (v2/v3 tasks, about 10M PPO steps)
PAPER = {"HalfCheetah-v5": (1106.8, 26.3), "Hopper-v5": (2808.6, 471.4), "Walker2d-v5": (1825.7, None)}


def main() -> None:
    out, runs = Path(sys.argv[1]), [Path(p) for p in sys.argv[2:]]
    rows, done, running, early = [], [], [], []
    for run in runs:
        if not (run / "report.json").exists():
            snap = run / ".rl.snapshot" / "state.json"
            if snap.exists():  # an rl stage still going: its curve so far, from its last snapshot
                running.append((run, json.loads(snap.read_text())))
            else:  # not at the learner yet: the stages it has finished
                finished = sorted(run.glob("*/DONE"), key=lambda p: p.stat().st_mtime)
                early.append((run, [p.parent.name for p in finished]))
            continue
        r = json.loads((run / "report.json").read_text())
        if any((r["task"], r["seed"]) == (o["task"], o["seed"]) for _, o in done):
            sys.exit(f"paper_preset.py: two runs of {r['task']} seed {r['seed']} given ({run}); give one per seed")
        done.append((run, r))
        dest = out / "runs" / run.name
        dest.mkdir(parents=True, exist_ok=True)
        for name in ("report.json", "report.md", "learning_curve.png", "noise_curve.png", "reward_scatter.png"):
            if (run / name).exists() and (run / name).resolve() != (dest / name).resolve():  # a copy already there
                shutil.copy(run / name, dest / name)
        resumed = run / "rl" / "resumed.json"
        rows.append((r, json.loads(resumed.read_text()) if resumed.exists() else []))
    lines = ["| task | seed | demonstrations mean (best), m | BC | random | LERP stochastic: return, length, m | "
             "deterministic | peak of curve (steps) | paper LERP | LERP - paper | beats the demonstrations | "
             "stage minutes (demonstrator / reward / rl) | resumed |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r, resumed in rows:
        d, rl, other = r["demos"], r["rl"], r["rl"].get("other_mode", {})
        peak = max(r["curve"], key=lambda p: p["mean_return"]) if r.get("curve") else None
        paper = PAPER.get(r["task"])
        t = r.get("timing", {})
        lines.append(
            f"| {r['task']} | {r['seed']} | {d['mean']:.1f} ({d['best']:.1f}), {d['mean_progress']:.1f} | "
            f"{r['bc']['mean']:.1f} | {r['random']['mean']:.1f} | {rl['mean']:.1f} +- {rl['std']:.1f}, "
            f"{rl['mean_length']:.0f}, {rl['mean_progress']:.1f} | {other.get('mean', float('nan')):.1f} | "
            + (f"{peak['mean_return']:.1f} ({peak['timesteps']}) | " if peak else "- | ")
            + (f"{paper[0]:.1f} | {rl['mean'] - paper[0]:+.1f} | " if paper else "- | - | ")
            + f"{'yes' if beats_with_progress(r) else 'no'} | "
            + " / ".join(f"{t[s] / 60:.0f}" if isinstance(t.get(s), int | float) else "-"
                         for s in ("demonstrator", "reward", "rl"))
            + (f" (rl: the last process only, from step {resumed[-1]['from_timesteps']})" if resumed else "")
            + f" | {', '.join(str(x['from_timesteps']) for x in resumed) or 'no'} |")
    tasks = sorted({r["task"] for r, _ in rows})
    if tasks:  # goal 3 per task: the seeds finished, against the paper's nine trials
        lines += ["", "Per task, over the finished seeds (stochastic evaluation; sample std over seeds):", "",
                  "| task | seeds | LERP return | min / max | forward progress, m | demonstrations | paper LERP "
                  "(nine trials) | LERP - paper | seeds at or above the paper's mean | seeds that beat their "
                  "demonstrations |", "|---|---|---|---|---|---|---|---|---|---|"]
        for task in tasks:
            rs = [r for r, _ in rows if r["task"] == task]
            rets = [r["rl"]["mean"] for r in rs]
            paper = PAPER.get(task)
            mean = mean_std(rets)[0]
            lines.append(
                f"| {task} | {', '.join(str(r['seed']) for r in rs)} | {format_mean_std(rets)} | "
                f"{min(rets):.1f} / {max(rets):.1f} | {format_mean_std([r['rl']['mean_progress'] for r in rs])} | "
                f"{format_mean_std([r['demos']['mean'] for r in rs])} | "
                + (f"{paper[0]:.1f}{f' +- {paper[1]:.1f}' if paper[1] is not None else ''} | {mean - paper[0]:+.1f} | "
                   f"{sum(x >= paper[0] for x in rets)} of {len(rets)} | " if paper else "- | - | - | ")
                + f"{sum(bool(beats_with_progress(r)) for r in rs)} of {len(rs)} |")
    if running:
        lines += ["", "Still running (the learner's curve so far, from its last snapshot; stochastic policy, 5 "
                  "episodes a point):", "",
                  "| run | steps so far | curve (steps: return, m) | demonstrations (return, m) |", "|---|---|---|---|"]
        for run, state in running:
            demos = json.loads((run / "demos" / "demos.json").read_text())
            curve = state["progress"]["curve"]
            shown = ", ".join(f"{p['timesteps'] // 1000}k: {p['mean_return']:.0f}, {p['mean_progress']:.1f}"
                              for p in curve[:: max(1, len(curve) // 8)])
            lines.append(f"| {run.name} | {state['timesteps']} | {shown} | "
                         f"{sum(demos['returns']) / len(demos['returns']):.1f}, "
                         f"{sum(demos['progress']) / len(demos['progress']):.1f} |")
    if early:
        lines += ["", "Not at the learner yet (a stage before rl is redone from its start if interrupted):", ""]
        lines += [f"- {run.name}: finished {', '.join(stages) or 'nothing yet'}" for run, stages in early]
    out.mkdir(parents=True, exist_ok=True)
    (out / "tables.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    panels = [(r["task"], r["seed"], r["curve"], r["demos"]["mean"], "") for _run, r in done]
    for run, state in running:  # the curve so far, marked as such
        demos = json.loads((run / "demos" / "demos.json").read_text())
        cfg = json.loads((run / "config.json").read_text())
        panels.append((cfg["task"], cfg["seed"], state["progress"]["curve"],
                       sum(demos["returns"]) / len(demos["returns"]), f", running ({state['timesteps'] / 1e6:.2f}M)"))
    if panels:  # one row per task, one column per seed
        row_of = {t: i for i, t in enumerate(sorted({p[0] for p in panels}))}
        col_of = {s: i for i, s in enumerate(sorted({p[1] for p in panels}))}
        fig, axes = plt.subplots(len(row_of), len(col_of), figsize=(5 * len(col_of), 3.4 * len(row_of)),
                                 squeeze=False)
        for ax in axes.flat:
            ax.set_visible(False)
        for task, seed, curve, demos_mean, note in panels:
            ax = axes[row_of[task], col_of[seed]]
            ax.set_visible(True)
            xs = [p["timesteps"] / 1e6 for p in curve]
            ax.plot(xs, [p["mean_return"] for p in curve], marker=".", label="LERP (true return)")
            ax.axhline(demos_mean, color="gray", ls="--", label="demonstrations")
            if task in PAPER:
                ax.axhline(PAPER[task][0], color="red", ls=":", label="paper LERP")
            ax.set_title(f"{task} seed {seed}, paper preset{note}", fontsize=9)
            ax.set_xlabel("PPO steps (millions)")
            ax.set_ylabel("return")
            ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / "learning_curves.png", dpi=110)


if __name__ == "__main__":
    main()
