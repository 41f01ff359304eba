"""``lerp analyze RUN...``: the paper's reward-inference analysis (Table 2 and Figure 2) for any runs.

For every run folder: correlation (Pearson, Spearman) of predicted and true returns per trajectory on
three sets, as in Table 2:

* synthetic: the held-out noise-injected rollouts (``rollouts/heldout.npz``, never used for training);
* initial: the demonstrations;
* unseen: trajectories of agents trained past the demonstrator: the run's own ``unseen`` stage (the
  demonstrator's later checkpoints rolled out) and/or a user's ``--unseen FILE.npz`` with true returns;
  "better" is the part of them whose true return exceeds the demonstrations' best;

and preference accuracy on the held-out test pairs, "entire" and "similar" (Figure 2). Runs are grouped
by task and objective (mean +- sample std over seeds). Any objective name is accepted, so baselines added later
(ME-IRL, ...) appear as further columns without changing this command.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lerp.analysis import stats  # noqa: E402
from lerp.config import from_dict  # noqa: E402
from lerp.data import trajectories as tj  # noqa: E402
from lerp.envs import get_task, task_spaces  # noqa: E402
from lerp.errors import LerpError  # noqa: E402
from lerp.io import read_json, write_json  # noqa: E402
from lerp.pipeline.helpers import run_reward_metrics  # noqa: E402
from lerp.pipeline.method import get_method  # noqa: E402
from lerp.pipeline.report import plot_reward_scatter  # noqa: E402
from lerp.pipeline.runs import RunFolder  # noqa: E402

SETS = ("synthetic", "initial", "unseen", "better")


def analyze_run(root: Path, unseen_files: dict[str, Path]) -> dict[str, Any]:
    """All reward-inference numbers of one run folder."""
    cfg_path = root / "config.json"
    if not cfg_path.exists():
        raise LerpError(f"{root} has no finished reward stage (no config.json: not a run folder; run `lerp run` "
                        "first)")
    cfg = from_dict(read_json(cfg_path))
    stage = get_method(cfg.method).reward_stage
    if stage is None or not (root / stage / "DONE").exists():
        raise LerpError(f"{root} has no finished reward stage{f' ({stage})' if stage else ''} (run `lerp run` "
                        "first)")
    task = cfg.task
    run = RunFolder(root, task, cfg.seed)
    unseen: list[tj.Trajectory] = []
    own = root / "unseen" / "unseen.npz"
    if run.is_done("unseen") and own.exists():
        unseen += tj.load(own, *task_spaces(task))
    if task in unseen_files:
        extra = tj.load(unseen_files[task], *task_spaces(task))
        if any(np.isnan(t.ret) for t in extra):
            raise LerpError(f"{unseen_files[task]}: unseen trajectories need true rewards (rews)")
        unseen += extra
    m = run_reward_metrics(run, cfg, unseen=unseen)
    if not m:
        raise LerpError(f"{root} has no held-out rollouts or test pairs (rollouts.heldout_per_level was 0)")
    m.pop("rl_reward_settings")
    m.update(task=task, method=cfg.method, objective=cfg.reward.objective, seed=cfg.seed, run=str(root),
             demos_best=max(m["points_initial"]["true"]), n_unseen=len(unseen),
             n_unseen_better=len(m["points_better"]["true"]))  # reward_metrics' "better" set
    write_json(root / "analysis.json", {k: v for k, v in m.items() if not k.startswith("points_")})
    return m


def _ms(values: list[float | None]) -> str:
    """Mean +- sample std over seeds to three places (a constant reward has no correlation: "(k of n)")."""
    return stats.format_mean_std(values, 3)


METRIC_KEYS = ["pref_acc_entire", "pref_acc_similar"] + [f"{k}_{s}" for s in SETS for k in ("corr", "spearman")]
"""The per-run numbers that Table 2 and Figure 2 average over seeds."""


def group_runs(per_run: list[dict[str, Any]]) -> tuple[dict[tuple[str, str], list[dict[str, Any]]],
                                                        list[dict[str, Any]]]:
    """The runs by (task, method), and per group each of :data:`METRIC_KEYS` as mean, sample std, count and
    values over its seeds (what ``report.json``'s ``groups`` holds)."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for m in per_run:
        groups[(m["task"], m.get("method") or m["objective"])].append(m)
    grouped = []
    for (task, method), ms in sorted(groups.items()):
        row: dict[str, Any] = {"task": task, "method": method, "seeds": [m["seed"] for m in ms]}
        for k in METRIC_KEYS:
            vals = [m.get(k) for m in ms]
            mean, std, n = stats.mean_std(vals)
            row[k] = {"mean": mean if n else None, "std": std if n > 1 else None, "n": n, "values": vals}
        grouped.append(row)
    return dict(groups), grouped


def analyze(runs: list[str | Path], out: Path, unseen: list[str] | None = None) -> dict[str, Any]:
    """Analyse ``runs`` and write ``out``/report.md, report.json and PNG figures."""
    unseen_files: dict[str, Path] = {}
    for item in unseen or []:
        if "=" in item:
            task, path = item.split("=", 1)
        else:
            path = item
            if not Path(path).exists():
                raise LerpError(f"no such file: {path}")
            task = tj.read_meta(path).get("task", "")
            if not task:
                raise LerpError(f"{path} names no task in its metadata; pass --unseen TASK=FILE")
        get_task(task)
        unseen_files[task] = Path(path)
    per_run = [analyze_run(Path(r), unseen_files) for r in runs]
    out.mkdir(parents=True, exist_ok=True)
    groups, grouped = group_runs(per_run)
    report = {"runs": [{k: v for k, v in m.items() if not k.startswith("points_")} for m in per_run],
              "groups": grouped}
    write_json(out / "report.json", report)
    (out / "report.md").write_text(markdown(groups))
    _figures(out, groups, per_run)
    return report


def markdown(groups: dict[tuple[str, str], list[dict[str, Any]]]) -> str:
    tasks = sorted({t for t, _ in groups})
    objs = sorted({o for _, o in groups})
    lines = ["# Reward inference", "",
             "## Correlation of predicted and true returns (Pearson; Spearman below), as in Table 2", ""]
    for kind in ("corr", "spearman"):
        lines += [f"### {'Pearson' if kind == 'corr' else 'Spearman'}", "",
                  "| task | " + " | ".join(f"{s}: {o}" for s in SETS for o in objs) + " |",
                  "|---|" + "---|" * (len(SETS) * len(objs))]
        for t in tasks:
            cells = [_ms([m.get(f"{kind}_{s}") for m in groups.get((t, o), [])]) for s in SETS for o in objs]
            lines.append(f"| {t} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += ["## Preference accuracy on held-out pairs (Figure 2)", "",
              "| task | method | seeds | similar | entire |", "|---|---|---|---|---|"]
    for (t, o), ms in sorted(groups.items()):
        lines.append(f"| {t} | {o} | {len(ms)} | {_ms([m['pref_acc_similar'] for m in ms])} | "
                     f"{_ms([m['pref_acc_entire'] for m in ms])} |")
    n_unseen = {t: sum(m["n_unseen"] for (tt, _), ms in groups.items() if tt == t for m in ms) for t in tasks}
    missing = [t for t, n in n_unseen.items() if n == 0]
    lines += ["", "Correlations and accuracies are those of the reward PPO optimises (each member normalised as the "
              "run's `--reward-norm` says, averaged, minus the control penalty); the raw ensemble mean's are in "
              "report.json as `raw_*`.",
              "", "Synthetic: held-out noise rollouts (not used in training). Initial: the demonstrations. "
              "Unseen: trajectories of agents trained past the demonstrator (the run's `unseen` stage or "
              "`--unseen FILE.npz`); better: those of them whose true return exceeds the demonstrations' best. "
              "Similar pairs: the sixth of test pairs with the smallest |log eta_i - log eta_j|."]
    if missing:
        lines += ["", f"No unseen trajectories for: {', '.join(missing)} (their runs kept no later demonstrator "
                  "checkpoints; pass `--unseen-steps` when training the demonstrator or `--unseen FILE.npz`)."]
    lines += ["", "Figures: `preference_accuracy.png` (Figure 2), `scatter_<run>.png` (per run)."]
    return "\n".join(lines) + "\n"


def _figures(out: Path, groups: dict[tuple[str, str], list[dict[str, Any]]], per_run: list[dict[str, Any]]) -> None:
    labels = [f"{t}\n{o}" for t, o in sorted(groups)]
    sim = [[m["pref_acc_similar"] for m in groups[k]] for k in sorted(groups)]
    ent = [[m["pref_acc_entire"] for m in groups[k]] for k in sorted(groups)]
    x = np.arange(len(labels))
    fig, ax = plt.subplots(figsize=(max(6, 1.3 * len(labels)), 4))
    for off, vals, name in ((-0.2, sim, "similar pairs"), (0.2, ent, "entire pairs")):
        spread = [stats.mean_std(v) for v in vals]
        ax.bar(x + off, [m for m, _, _ in spread], 0.4, yerr=[s if n > 1 else 0.0 for _, s, n in spread], capsize=3,
               label=name)
    ax.set_xticks(x, labels, fontsize=7)
    ax.set_ylim(0.4, 1.0)
    ax.set_ylabel("preference accuracy")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "preference_accuracy.png", dpi=100)
    plt.close(fig)
    for m in per_run:
        plot_reward_scatter(m, f"{m['task']} {m['method']} seed {m['seed']}",
                            out / f"scatter_{Path(m['run']).name}.png")
