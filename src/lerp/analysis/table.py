"""``lerp table``: Table 1 (returns over trials), Figure 1 (learning curves) and aggregates over tasks.

Reads every run's ``report.json`` (a sweep folder's ``runs/``, or run folders named one by one) and writes

* ``table1.md`` / ``table1.json``: per task the demonstrations' mean and best, BC and random, and per
  method Avg. and Stdev. over trials (the paper's layout), with the number of trials and how many beat
  the demonstrations' mean; the policy mode of the evaluation is stated;
* ``figure1.png``: ground-truth return against PPO steps, mean and a band of one standard deviation over
  trials per method, one panel per task, the demonstrations' mean and best as lines;
* aggregates over tasks (in ``table1.md``, ``aggregates.png``): IQM of demonstration-normalised scores
  with 95% stratified-bootstrap intervals, the probability that one method beats another, and the paper's
  "average increase" over the demonstrations' mean and best (mean over tasks of (R - D) / |D|);
* paired differences per task (in ``table1.md`` and ``table1.json``): for two methods run on the same seeds'
  data, the mean over those seeds of the difference of their returns, with a 95% percentile bootstrap
  interval over seeds (the fair comparison of two methods: each seed's demonstrations, BC and noise
  rollouts are the same for both).
"""

from __future__ import annotations

import zlib
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lerp.analysis import stats  # noqa: E402
from lerp.analysis.paper import TABLE1  # noqa: E402
from lerp.analysis.summary import choose_mode, in_mode, load_reports  # noqa: E402
from lerp.errors import LerpError  # noqa: E402
from lerp.io import save_figure, write_json  # noqa: E402
from lerp.outcome import beats_with_progress  # noqa: E402
from lerp.plotting import curve_style, padded_limits  # noqa: E402
from lerp.seeds import format_seeds  # noqa: E402


def find_runs(paths: Sequence[str | Path]) -> tuple[list[Path], list[Path]]:
    """Run folders with a report, and those without one (unfinished or failed): each path a run folder, or
    a folder (a sweep's ``runs/`` or above) holding some."""
    out: list[Path] = []
    unfinished: list[Path] = []
    for p in map(Path, paths):
        if (p / "report.json").exists():
            out.append(p)
        elif (p / "run.json").exists():
            unfinished.append(p)
        elif p.is_dir():
            inner = p / "runs" if (p / "runs").is_dir() else p
            runs = {f.parent for name in ("report.json", "run.json") for f in inner.glob(f"*/{name}")}
            for run in sorted(runs):
                (out if (run / "report.json").exists() else unfinished).append(run)
        else:
            raise LerpError(f"no such run or sweep folder: {p}")
    if not out:
        raise LerpError(f"no run reports under {', '.join(map(str, paths))}")
    return out, unfinished


def _ms(v: list[float | None]) -> tuple[float, float]:
    mean, std, _ = stats.mean_std(v)
    return mean, std


def _num(x: float, digits: int = 1) -> str:
    return "n/a" if not np.isfinite(x) else f"{x:.{digits}f}"


def _ci(interval: Sequence[float], digits: int = 2) -> str:
    lo, hi = interval
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "n/a (one run a task)"
    return f"[{lo:.{digits}f}, {hi:.{digits}f}]"


def step_budget(timesteps: int, rollout: int) -> str:
    """The budget a PPO of ``rollout`` steps a rollout (envs x steps) trained ``timesteps`` for, as its roundest
    number: PPO ends at the first whole rollout past its budget, so the budget is in (timesteps - rollout,
    timesteps]. 500736 steps of 1024 a rollout: '500k'; 12500992: '12.5M'."""
    digits = len(str(timesteps))
    for keep in range(1, digits + 1):
        unit = 10 ** (digits - keep)
        budget = timesteps // unit * unit
        if budget > timesteps - max(rollout, 1):
            break
    for div, suffix in ((1_000_000, "M"), (1_000, "k")):
        if budget >= div:
            return f"{budget / div:.12g}{suffix}"
    return str(budget)


def learner_label(learner: dict[str, Any] | None, timesteps: int | None = None) -> str:
    """One line for a report's ``learner`` (the PPO that trained the evaluated policy), with its budget where
    ``timesteps`` (the steps it trained, ``rl.timesteps``) are known (:func:`step_budget`)."""
    if not learner:
        return "not recorded"
    warm = f", critic warm-up {learner['critic_warmup']} rollouts" if learner.get("critic_warmup") else ""
    if learner.get("anchor"):
        warm += f", KL to BC {learner['anchor']:g} over {learner['anchor_steps']} steps"
    start = (f"from BC (log std {learner['init_log_std']:g}{warm})" if learner.get("init") == "bc"
             else f"from {learner.get('init', 'scratch')}")
    arch = " x ".join(str(h) for h in learner.get("net_arch", []))
    # reports before ``policy`` was recorded: an empty net_arch was the CNN policy's (linear heads on its features)
    policy = learner.get("policy") or ("CnnPolicy" if not arch else "MlpPolicy")
    net = (f"the Nature CNN, {'hidden ' + arch if arch else 'linear heads'}" if policy == "CnnPolicy"
           else f"MLP {arch}")
    kl = f", target KL {learner['target_kl']:g}" if learner.get("target_kl") is not None else ""
    budget = (f", {step_budget(int(timesteps), int(learner['n_envs']) * int(learner['n_steps']))} steps"
              if timesteps else "")
    return (f"{learner['algorithm']} {learner['n_envs']} envs x {learner['n_steps']} steps, minibatch "
            f"{learner['batch_size']}, {learner['n_epochs']} epochs, lr {learner['learning_rate']:g}, {net}"
            f"{kl}, {start}{budget}")


def build(reports: list[dict[str, Any]], seed: int = 0, reps: int = 2000,
          unfinished: Sequence[str | Path] = ()) -> dict[str, Any]:
    """Table 1 and the aggregates of ``reports``. Every learned policy is taken in one mode
    (:func:`~lerp.analysis.summary.choose_mode`); runs without an evaluation, and ``unfinished`` folders,
    are listed as left out, never averaged silently; runs whose demonstrations are not above random have no
    normalised score and are left out of the aggregates, counted."""
    mode = choose_mode(reports)
    by: dict[str, dict[str, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    left_out = [str(p) for p in unfinished]
    for r in reports:
        r = {**r, "rl": in_mode(r, mode)}
        name = r.get("_path", f"{r.get('task')} seed {r.get('seed')}")
        if r.get("rl") and r.get("demos") and r.get("random") and r["rl"]["mean"] is not None:
            by[r["task"]][r.get("method") or r["objective"]].append(r)
        else:
            left_out.append(name if not r.get("rl") or r["rl"]["mean"] is not None else
                            f"{name} (evaluated {r['rl']['other_mode']['policy_mode']} only)")
    if not by:
        raise LerpError("no finished runs (with an evaluated policy) among the reports")
    tasks = sorted(by)
    methods = sorted({m for t in tasks for m in by[t]})
    rows = []
    for t in tasks:
        # the demonstrations and baselines once per seed's data, however many methods ran on it
        data = list({(r["seed"], r["demos"]["mean"]): r for m in by[t] for r in by[t][m]}.values())
        row: dict[str, Any] = {"task": t, "demos_mean": _ms([r["demos"]["mean"] for r in data])[0],
                               "demos_best": _ms([r["demos"]["best"] for r in data])[0],
                               "bc": _ms([r["bc"]["mean"] for r in data]),
                               "random": _ms([r["random"]["mean"] for r in data])[0],
                               "demos_progress": _ms([r["demos"].get("mean_progress") for r in data])[0],
                               "methods": {}}
        for m in methods:
            rs = by[t].get(m, [])
            rets = [r["rl"]["mean"] for r in rs]
            own_demos = _ms([r["demos"]["mean"] for r in rs])[0]
            own_best = _ms([r["demos"]["best"] for r in rs])[0]
            row["methods"][m] = {"avg": _ms(rets)[0], "stdev": _ms(rets)[1], "trials": len(rs),
                                 "seeds": [r["seed"] for r in rs], "returns": rets,
                                 "policy_modes": sorted({r["rl"]["policy_mode"] for r in rs
                                                        if r["rl"].get("policy_mode")}),
                                 "demos_mean": own_demos, "demos_best": own_best,
                                 "beats_demos": sum(r["rl"]["mean"] > r["demos"]["mean"] for r in rs),
                                 "beats_with_progress": sum(beats_with_progress(r) for r in rs),
                                 "progress": _ms([r["rl"].get("mean_progress") for r in rs])[0],
                                 "learners": sorted({learner_label(r.get("learner"), r["rl"].get("timesteps"))
                                                     for r in rs
                                                     if r.get("learner") or "learner" not in r}),
                                 "machines": machines(rs),
                                 "normalized": [stats.normalized(r["rl"]["mean"], r["random"]["mean"],
                                                                 r["demos"]["mean"]) for r in rs]}
        rows.append(row)
    def scores(row: dict[str, Any], m: str) -> np.ndarray:
        v = np.array(row["methods"][m]["normalized"], float)
        return v[np.isfinite(v)]

    agg: dict[str, Any] = {}
    for m in methods:
        per_task = [s for row in rows if len(s := scores(row, m))]
        if not per_task:
            continue
        allv = np.concatenate(per_task)
        lo, hi = stats.stratified_bootstrap(per_task, stats.iqm, cell_rng(seed, "iqm", m), reps)
        cells = [row["methods"][m] for row in rows if row["methods"][m]["trials"]]
        inc_mean = [(c["avg"] - c["demos_mean"]) / abs(c["demos_mean"]) for c in cells if c["demos_mean"]]
        inc_best = [(c["avg"] - c["demos_best"]) / abs(c["demos_best"]) for c in cells if c["demos_best"]]
        agg[m] = {"iqm": stats.iqm(allv), "iqm_ci": [lo, hi], "mean_normalized": float(np.mean(allv)),
                  "tasks": len(per_task), "runs": int(len(allv)),
                  "no_score": sum(c["trials"] for c in cells) - int(len(allv)),
                  "increase_over_demos_mean": float(np.mean(inc_mean)) if inc_mean else float("nan"),
                  "increase_over_demos_best": float(np.mean(inc_best)) if inc_best else float("nan")}
    pairs = {}
    for a in methods:
        for b in methods:
            if a == b:
                continue
            common = [row for row in rows if len(scores(row, a)) and len(scores(row, b))]
            if not common:
                continue
            xs = [scores(row, a) for row in common]
            ys = [scores(row, b) for row in common]
            pairs[f"{a}>{b}"] = {"p": stats.probability_of_improvement(xs, ys),
                                 "ci": list(stats.improvement_interval(xs, ys, cell_rng(seed, "improvement", a, b),
                                                                       reps)),
                                 "tasks": len(common)}
    return {"tasks": tasks, "methods": methods, "rows": rows, "aggregates": agg, "improvement": pairs,
            "paired": paired_differences(rows, methods, seed, reps), "policy_mode": mode, "left_out": left_out}


def cell_rng(seed: int, *key: str) -> np.random.Generator:
    """The bootstrap's random numbers for one interval of the table, from ``seed`` and what the interval is of
    (e.g. ``"paired", "Hopper-v5", "lerp", "drex"``): an interval depends on its own data alone, so adding runs of
    another task or method leaves it where it was."""
    return np.random.default_rng([seed, zlib.crc32("|".join(key).encode())])


def paired_differences(rows: list[dict[str, Any]], methods: list[str], seed: int = 0,
                       reps: int = 2000) -> list[dict[str, Any]]:
    """Per task and pair of methods with at least two seeds in common, ``a - b`` of their returns on each common
    seed (the same data for both), its mean and 95% percentile bootstrap interval over seeds (random numbers from
    :func:`cell_rng` of the task and the two methods). ``a`` is the method with the higher mean difference, so
    every ``mean`` is >= 0 and the interval says whether it could be 0."""
    out = []
    for row in rows:
        for i, a in enumerate(methods):
            for b in methods[i + 1:]:
                ca, cb = row["methods"][a], row["methods"][b]
                ra, rb = dict(zip(ca["seeds"], ca["returns"], strict=True)), dict(zip(cb["seeds"], cb["returns"],
                                                                                     strict=True))
                common = sorted(set(ra) & set(rb))
                if len(common) < 2:
                    continue
                diff = np.array([ra[s] - rb[s] for s in common], float)
                first, second = (a, b) if diff.mean() >= 0 else (b, a)
                diff = diff if first == a else -diff
                rng = cell_rng(seed, "paired", row["task"], *sorted((a, b)))
                lo, hi = stats.stratified_bootstrap([diff], np.mean, rng, reps)
                out.append({"task": row["task"], "a": first, "b": second, "seeds": common,
                            "mean": float(diff.mean()), "ci": [lo, hi],
                            "a_ahead": int((diff > 0).sum())})
    return out


def progress_is_return(t: dict[str, Any]) -> bool:
    """Whether every task of ``t`` measures its progress as its return (a game's score on Atari): the
    demonstrations' and every method's mean progress equal to their mean returns, so a progress column would
    repeat the return beside it."""
    return all(row["demos_progress"] == row["demos_mean"]
               and all(c["progress"] == c["avg"] for c in row["methods"].values() if c["trials"])
               for row in t["rows"])


def markdown(t: dict[str, Any]) -> str:
    ms = t["methods"]
    with_progress = not progress_is_return(t)
    if with_progress:
        intro = ("Stdev. (sample, n - 1) over trials (seeds), the mean progress (the task's progress measure) beside "
                 "it; `trials (beats / with progress)`: trials, those above the demonstrations' mean return, and "
                 "those above it with at least the demonstrations' progress.")
    else:
        intro = ("Stdev. (sample, n - 1) over trials (seeds); `trials (beats)`: trials, and those above the "
                 "demonstrations' mean return (every task's progress measure is its return here).")
    progress = ["progress"] if with_progress else []
    trials = "trials (beats / with progress)" if with_progress else "trials (beats)"
    head = ["task", "demos mean", "demos best", *(f"demos {c}" for c in progress), "BC", "random",
            *(f"{m} {c}" for m in ms for c in ("Avg.", "Stdev.", *progress, trials))]
    lines = ["# Table 1: returns over trials", "",
             f"Ground-truth return of PPO on each method's learned reward, {t['policy_mode']} policy; Avg. and "
             f"{intro} Demos, BC and random: once per seed's data.", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in t["rows"]:
        cells = [row["task"], _num(row["demos_mean"]), _num(row["demos_best"]),
                 *([_num(row["demos_progress"])] if with_progress else []), _num(row["bc"][0]), _num(row["random"])]
        for m in ms:
            c = row["methods"][m]
            if not c["trials"]:
                cells += [""] * (2 + len(progress)) + ["0"]
                continue
            beats = f"{c['beats_demos']} / {c['beats_with_progress']}" if with_progress else f"{c['beats_demos']}"
            cells += [_num(c["avg"]), _num(c["stdev"]), *([_num(c["progress"])] if with_progress else []),
                      f"{c['trials']} ({beats})"]
        lines.append("| " + " | ".join(cells) + " |")
    single = sorted({f"{m} ({mode})" for row in t["rows"] for m, c in row["methods"].items()
                     for mode in c.get("policy_modes", []) if mode != t["policy_mode"]})
    if single:
        lines += ["", f"Policies with one mode (BC, random), shown as they are: {', '.join(single)}."]
    lines += learner_lines(t)
    lines += machine_lines(t)
    if t.get("left_out"):
        lines += ["", f"Left out (no evaluated policy yet, failed, or not in this mode): {', '.join(t['left_out'])}."]
    lines += ["", "## Aggregates over tasks", "",
              "Demonstration-normalised score (R - random) / (demos - random) per run (none where the demonstrations "
              "are not above random: `no score`). IQM with a 95% stratified bootstrap interval; the paper's average "
              "increase over the demonstrations' mean and best (mean over tasks of (Avg. - D) / |D|, D of the "
              "method's own runs).", "",
              "| method | tasks | runs | no score | IQM | 95% CI | mean | increase over demos mean | over demos best |",
              "|---|---|---|---|---|---|---|---|---|"]
    for m, a in t["aggregates"].items():
        lines.append(f"| {m} | {a['tasks']} | {a['runs']} | {a['no_score']} | {a['iqm']:.2f} | "
                     f"{_ci(a['iqm_ci'])} | {a['mean_normalized']:.2f} | "
                     f"{_num(100 * a['increase_over_demos_mean'], 0)}% | "
                     f"{_num(100 * a['increase_over_demos_best'], 0)}% |")
    if t["improvement"]:
        lines += ["", "Probability of improvement P(X > Y) (per task over pairs of runs, averaged over tasks; "
                  "95% stratified bootstrap interval):", "", "| X > Y | P | 95% CI | tasks |", "|---|---|---|---|"]
        lines += [f"| {k.replace('>', ' > ')} | {v['p']:.2f} | {_ci(v['ci'])} | {v['tasks']} |"
                  for k, v in t["improvement"].items()]
    if t.get("paired"):
        lines += ["", "## Paired differences", "",
                  "Per task, two methods on the same seeds (the same demonstrations, BC and noise rollouts): the mean "
                  "over those seeds of A's return minus B's, with a 95% percentile bootstrap interval over seeds; an "
                  "interval that holds 0 does not order the two.", "",
                  "| task | A - B | seeds | mean | 95% CI | seeds with A ahead |", "|---|---|---|---|---|---|"]
        lines += [f"| {d['task']} | {d['a']} - {d['b']} | {len(d['seeds'])} | {_num(d['mean'])} | "
                  f"[{_num(d['ci'][0])}, {_num(d['ci'][1])}] | {d['a_ahead']} of {len(d['seeds'])} |"
                  for d in t["paired"]]
    lines += paper_lines(t)
    lines += ["", "Figures: `figure1.png` (learning curves, mean +- std over trials), `aggregates.png` (IQM)."]
    return "\n".join(lines) + "\n"


def learner_lines(t: dict[str, Any]) -> list[str]:
    """The learners' PPO settings under the table, each with the cells it trained; a cell whose runs had more than
    one is named (its Avg. mixes configurations)."""
    used: dict[str, list[str]] = defaultdict(list)
    mixed = []
    for row in t["rows"]:
        for m, c in row["methods"].items():
            for label in c.get("learners", []):
                used[label].append(f"{row['task']} {m}")
            if len(c.get("learners", [])) > 1:
                mixed.append(f"{row['task']} {m}")
    if not used:
        return []
    out = ["", "Learners (the PPO that trained each evaluated policy):", ""]
    out += [f"- {label}: {', '.join(cells)}" for label, cells in used.items()]
    if mixed:
        out += ["", f"Mixed learner settings within a cell (its Avg. mixes them): {', '.join(mixed)}."]
    return out


def run_cpu(report: dict[str, Any]) -> str:
    """The CPU the run's policy was trained on, as its report's stack names it (its learner's stage, else the last
    stage that names one); ``unknown`` for a report without one."""
    stack = report.get("stack") or {}
    for stage in ("rl", *reversed(list(stack))):
        cpu = (stack.get(stage) or {}).get("cpu")
        if cpu:
            return str(cpu)
    return "unknown"


def machines(runs: list[dict[str, Any]]) -> dict[str, list[int]]:
    """The seeds of ``runs`` by the CPU each trained on."""
    out: dict[str, list[int]] = defaultdict(list)
    for r in runs:
        out[run_cpu(r)].append(r["seed"])
    return {cpu: sorted(out[cpu]) for cpu in sorted(out)}


def machine_lines(t: dict[str, Any]) -> list[str]:
    """The CPUs the table's runs were trained on, each with its cells and seeds: an outcome depends on the CPU as
    well as on the seed and the code, so a table made on more than one machine says which runs came from which."""
    used: dict[str, list[str]] = defaultdict(list)
    for row in t["rows"]:
        for m, c in row["methods"].items():
            for cpu, seeds in c.get("machines", {}).items():
                used[cpu].append(f"{row['task']} {m} ({seed_list(seeds)})")
    if not used:
        return []
    return ["", "Machines (the CPU each run's learner trained on; an outcome depends on it as well as on the seed):",
            ""] + [f"- {cpu}: {', '.join(cells)}" for cpu, cells in used.items()]


def seed_list(seeds: list[int]) -> str:
    """Seeds as ranges: [0, 1, 2, 5, 7, 8] -> 'seeds 0-2, 5, 7-8'; one seed -> 'seed 4'."""
    return ("seed " if len(seeds) == 1 else "seeds ") + format_seeds(seeds).replace(",", ", ")


def figure1(reports: list[dict[str, Any]], t: dict[str, Any], path: Path) -> None:
    tasks = t["tasks"]
    cols = min(3, len(tasks))
    rows = int(np.ceil(len(tasks) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 3.6 * rows), squeeze=False)
    for ax, task in zip(axes.flat, tasks, strict=False):
        row = next(r for r in t["rows"] if r["task"] == task)
        shown: list[float] = [row["demos_mean"], row["demos_best"]]
        for k, m in enumerate(t["methods"]):
            curves = [r["curve"] for r in reports if r["task"] == task and (r.get("method") or r["objective"]) == m
                      and r.get("curve")]
            if not curves:
                continue
            n = min(len(c) for c in curves)
            xs = np.array([p["timesteps"] for p in curves[0][:n]])
            ys = np.array([[p["mean_return"] for p in c[:n]] for c in curves])
            mean, std = ys.mean(0), ys.std(0, ddof=1) if len(ys) > 1 else np.zeros(ys.shape[1])
            line, = ax.plot(xs, mean, label=f"{m} ({len(curves)})", zorder=2 + k, **curve_style(k))
            ax.fill_between(xs, mean - std, mean + std, alpha=0.15, color=line.get_color(), zorder=1)
            shown += [*(mean - std), *(mean + std)]
        ax.axhline(row["demos_mean"], color="k", ls="--", lw=1, label="demos mean")
        ax.axhline(row["demos_best"], color="gray", ls=":", lw=1, label="demos best")
        ax.set_ylim(*padded_limits(shown))  # the demonstrations' lines inside the frame, not on it
        ax.set_title(task, fontsize=10)
        ax.set_xlabel("PPO steps")
        ax.set_ylabel("ground-truth return")
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(tasks):]:
        ax.axis("off")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def aggregates_plot(t: dict[str, Any], path: Path) -> None:
    agg = t["aggregates"]
    names = list(agg)
    fig, ax = plt.subplots(figsize=(max(4, 1.2 * len(names)), 3.5))
    vals = [agg[m]["iqm"] for m in names]
    err = np.nan_to_num(np.array([[agg[m]["iqm"] - agg[m]["iqm_ci"][0] for m in names],
                                  [agg[m]["iqm_ci"][1] - agg[m]["iqm"] for m in names]]))  # no bar: one run a task
    ax.bar(names, vals, yerr=err, capsize=4)
    ax.axhline(1.0, color="k", ls="--", lw=1, label="demonstrations")
    ax.axhline(0.0, color="gray", ls=":", lw=1, label="random")
    ax.set_ylim(*padded_limits([*vals, *(v for m in names for v in agg[m]["iqm_ci"] if np.isfinite(v)), 0.0,
                                1.0]))  # random inside
    ax.set_ylabel("IQM of normalised score")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def paper_rows(t: dict[str, Any]) -> list[dict[str, Any]]:
    """The paper's Table 1 (:data:`lerp.analysis.paper.TABLE1`) beside each of ``t``'s cells it has: per task,
    BC, random and each method, this table's Avg., Stdev. and trials, and the paper's Avg. and Stdev."""
    out = []
    for row in t["rows"]:
        theirs = TABLE1.get(row["task"], {})
        ours = {"bc": (row["bc"][0], row["bc"][1], None), "random": (row["random"], None, None),
                **{m: (c["avg"], c["stdev"], c["trials"]) for m, c in row["methods"].items() if c["trials"]}}
        for m, (avg, std, trials) in ours.items():
            if m in theirs:
                out.append({"task": row["task"], "method": m, "avg": avg, "stdev": std, "trials": trials,
                            "paper_avg": theirs[m][0], "paper_stdev": theirs[m][1]})
    return out


def paper_lines(t: dict[str, Any]) -> list[str]:
    if not t.get("paper"):
        return []
    lines = ["", "## Beside the paper's Table 1", "",
             "This table's Avg. +- Stdev. (trials) and the paper's (nine trials, about 10M PPO steps; its MuJoCo tasks "
             "are v2/v3, whose returns are not directly comparable with v5's). BC and random: the mean over seeds' "
             "data.", "", "| task | method | here | paper |", "|---|---|---|---|"]
    for r in t["paper"]:
        here = _num(r["avg"]) + (f" +- {_num(r['stdev'])}" if r["stdev"] is not None else "") + \
            (f" ({r['trials']})" if r["trials"] is not None else "")
        lines.append(f"| {r['task']} | {r['method']} | {here} | {r['paper_avg']:.1f} +- {r['paper_stdev']:.1f} |")
    return lines


def write_table(paths: Sequence[str | Path], out: Path, seed: int = 0, reps: int = 2000,
                paper: bool = False) -> dict[str, Any]:
    """Table 1, Figure 1 and the aggregates of the runs under ``paths`` into ``out``; with ``paper``, the paper's
    Table 1 beside each cell it has (``paper`` in ``table1.json``, a section of ``table1.md``)."""
    found, unfinished = find_runs(paths)
    reports = load_reports(found)
    t = build(reports, seed, reps, unfinished)
    if paper:
        t["paper"] = paper_rows(t)
    out.mkdir(parents=True, exist_ok=True)
    (out / "table1.md").write_text(markdown(t))
    write_json(out / "table1.json", t)
    figure1(reports, t, out / "figure1.png")
    aggregates_plot(t, out / "aggregates.png")
    return t
