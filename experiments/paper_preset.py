"""LERP at the paper preset (10M PPO steps on the learned reward) against the paper's Table 1.

    python -m experiments.paper_preset --out results/paper-preset RUN... [--collect]

Per run: the demonstrations (mean, best, progress), BC, random, the learner (stochastic evaluation, the
deterministic mode beside it, episode length and progress), the best point of its learning curve, the paper's
LERP return and the distance to it, whether it beats the demonstrations with their progress, the stage times and
the steps its learner resumed from (``rl/resumed.json``, or the report's note of it); per task mean +- sample std
over the finished seeds; one figure with every run's learning curve beside its demonstrations and the paper's
number. A run still in its learner shows its curve so far (its last snapshot). ``--collect`` copies each finished
run's report.json under OUT/runs/.
"""

from __future__ import annotations

import argparse
import re
import shutil
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from experiments.common import beats, ms  # noqa: E402
from lerp.analysis import stats  # noqa: E402
from lerp.analysis.paper import TABLE1  # noqa: E402
from lerp.analysis.summary import load_reports  # noqa: E402
from lerp.errors import LerpError  # noqa: E402
from lerp.io import read_json  # noqa: E402

# the paper's Table 1, LERP, mean +- std over nine trials (v2/v3 tasks, about 10M PPO steps)
PAPER = {task: row["lerp"] for task, row in TABLE1.items()}  # the paper's LERP (Avg., Stdev.)
_RESUMED = re.compile(r"went on from its snapshot at ([0-9, ]+) steps")


def resumed_from(run: Path, r: dict[str, Any]) -> list[int]:
    """The steps the learner went on from after interruptions: rl/resumed.json, else the report's note."""
    path = run / "rl" / "resumed.json"
    if path.exists():
        return [int(x["from_timesteps"]) for x in read_json(path)]
    for note in r.get("notes", []):
        if m := _RESUMED.search(note):
            return [int(x) for x in m.group(1).split(",")]
    return []


def _row(r: dict[str, Any], resumed: list[int]) -> str:
    d, rl, other = r["demos"], r["rl"], r["rl"].get("other_mode", {})
    peak = max(r["curve"], key=lambda p: p["mean_return"]) if r.get("curve") else None
    paper = PAPER.get(r["task"])
    t = r.get("timing", {})
    return (f"| {r['task']} | {r['seed']} | {d['mean']:.1f} ({d['best']:.1f}), {d['mean_progress']:.1f} | "
            f"{r['bc']['mean']:.1f} | {r['random']['mean']:.1f} | {rl['mean']:.1f} +- {rl['std']:.1f}, "
            f"{rl['mean_length']:.0f}, {rl['mean_progress']:.1f} | {other.get('mean', float('nan')):.1f} | "
            + (f"{peak['mean_return']:.1f} ({peak['timesteps']}) | " if peak else "- | ")
            + (f"{paper[0]:.1f} | {rl['mean'] - paper[0]:+.1f} | " if paper else "- | - | ")
            + f"{'yes' if beats(r) else 'no'} | "
            + " / ".join(f"{t[s] / 60:.0f}" if isinstance(t.get(s), int | float) else "-"
                         for s in ("demonstrator", "reward", "rl"))
            + (f" (rl: the last process only, from step {resumed[-1]})" if resumed else "")
            + f" | {', '.join(map(str, resumed)) or 'no'} |")


def tables(runs: list[Path], out: Path, collect: bool = False) -> str:
    rows: list[tuple[dict[str, Any], list[int]]] = []
    done: list[tuple[Path, dict[str, Any]]] = []
    running: list[tuple[Path, dict[str, Any]]] = []
    early: list[tuple[Path, list[str]]] = []
    for run in runs:
        if not (run / "report.json").exists():
            snap = run / ".rl.snapshot" / "state.json"
            if snap.exists():  # an rl stage still going: its curve so far, from its last snapshot
                running.append((run, read_json(snap)))
            else:  # not at the learner yet: the stages it has finished
                finished = sorted(run.glob("*/DONE"), key=lambda p: p.stat().st_mtime)
                early.append((run, [p.parent.name for p in finished]))
            continue
        (r,) = load_reports([run])
        if any((r["task"], r["seed"]) == (o["task"], o["seed"]) for _, o in done):
            raise LerpError(f"two runs of {r['task']} seed {r['seed']} given ({run}); give one per seed")
        done.append((run, r))
        if collect and (run / "report.json").resolve() != (out / "runs" / run.name / "report.json").resolve():
            (out / "runs" / run.name).mkdir(parents=True, exist_ok=True)
            shutil.copy(run / "report.json", out / "runs" / run.name / "report.json")
        rows.append((r, resumed_from(run, r)))
    lines = ["| task | seed | demonstrations mean (best), m | BC | random | LERP stochastic: return, length, m | "
             "deterministic | peak of curve (steps) | paper LERP | LERP - paper | beats the demonstrations | "
             "stage minutes (demonstrator / reward / rl) | resumed |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    lines += [_row(r, resumed) for r, resumed in rows]
    tasks = sorted({r["task"] for r, _ in rows})
    if tasks:  # per task, the seeds finished, against the paper's nine trials
        lines += ["", "Per task, over the finished seeds (stochastic evaluation; sample std over seeds):", "",
                  "| task | seeds | LERP return | min / max | forward progress, m | demonstrations | paper LERP "
                  "(nine trials) | LERP - paper | seeds at or above the paper's mean | seeds that beat their "
                  "demonstrations |", "|---|---|---|---|---|---|---|---|---|---|"]
        for task in tasks:
            rs = [r for r, _ in rows if r["task"] == task]
            rets = [r["rl"]["mean"] for r in rs]
            paper = PAPER.get(task)
            mean = stats.mean_std(rets)[0]
            lines.append(
                f"| {task} | {', '.join(str(r['seed']) for r in rs)} | {ms(rets, 1)} | "
                f"{min(rets):.1f} / {max(rets):.1f} | {ms([r['rl']['mean_progress'] for r in rs], 1)} | "
                f"{ms([r['demos']['mean'] for r in rs], 1)} | "
                + (f"{paper[0]:.1f}{f' +- {paper[1]:.1f}' if paper[1] is not None else ''} | {mean - paper[0]:+.1f} | "
                   f"{sum(x >= paper[0] for x in rets)} of {len(rets)} | " if paper else "- | - | - | ")
                + f"{sum(beats(r) for r in rs)} of {len(rs)} |")
    if running:
        lines += ["", "Still running (the learner's curve so far, from its last snapshot; stochastic policy, 5 "
                  "episodes a point):", "",
                  "| run | steps so far | curve (steps: return, m) | demonstrations (return, m) |", "|---|---|---|---|"]
        for run, state in running:
            demos = read_json(run / "demos" / "demos.json")
            curve = state["progress"]["curve"]
            shown = ", ".join(f"{p['timesteps'] // 1000}k: {p['mean_return']:.0f}, {p['mean_progress']:.1f}"
                              for p in curve[:: max(1, len(curve) // 8)])
            lines.append(f"| {run.name} | {state['timesteps']} | {shown} | "
                         f"{sum(demos['returns']) / len(demos['returns']):.1f}, "
                         f"{sum(demos['progress']) / len(demos['progress']):.1f} |")
    if early:
        lines += ["", "Not at the learner yet (a stage before rl is redone from its start if interrupted):", ""]
        lines += [f"- {run.name}: finished {', '.join(stages) or 'nothing yet'}" for run, stages in early]
    panels = [(r["task"], r["seed"], r["curve"], r["demos"]["mean"], "") for _run, r in done]
    for run, state in running:  # the curve so far, marked as such
        demos = read_json(run / "demos" / "demos.json")
        cfg = read_json(run / "config.json")
        panels.append((cfg["task"], cfg["seed"], state["progress"]["curve"],
                       sum(demos["returns"]) / len(demos["returns"]), f", running ({state['timesteps'] / 1e6:.2f}M)"))
    out.mkdir(parents=True, exist_ok=True)
    if panels:
        figure(panels, out / "learning_curves.png")
    return "\n".join(lines) + "\n"


def figure(panels: list[tuple[str, int, list[dict[str, Any]], float, str]], path: Path) -> None:
    """One row per task, one column per seed: the learner's true return, its demonstrations, the paper's LERP."""
    row_of = {t: i for i, t in enumerate(sorted({p[0] for p in panels}))}
    col_of = {s: i for i, s in enumerate(sorted({p[1] for p in panels}))}
    fig, axes = plt.subplots(len(row_of), len(col_of), figsize=(5 * len(col_of), 3.4 * len(row_of)), squeeze=False)
    for ax in axes.flat:
        ax.set_visible(False)
    for task, seed, curve, demos_mean, note in panels:
        ax = axes[row_of[task], col_of[seed]]
        ax.set_visible(True)
        ax.plot([p["timesteps"] / 1e6 for p in curve], [p["mean_return"] for p in curve], marker=".",
                label="LERP (true return)")
        ax.axhline(demos_mean, color="gray", ls="--", label="demonstrations")
        if task in PAPER:
            ax.axhline(PAPER[task][0], color="red", ls=":", label="paper LERP")
        ax.set_title(f"{task} seed {seed}, paper preset{note}", fontsize=9)
        ax.set_xlabel("PPO steps (millions)")
        ax.set_ylabel("return")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m experiments.paper_preset", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", type=Path, help="run folders, one per task and seed")
    ap.add_argument("--out", type=Path, required=True, help="folder for tables.md and learning_curves.png")
    ap.add_argument("--collect", action="store_true", help="copy each finished run's report.json under OUT/runs/")
    args = ap.parse_args(argv)
    text = tables(args.runs, args.out, args.collect)
    (args.out / "tables.md").write_text(text)
    print(text, end="")


if __name__ == "__main__":
    main()
