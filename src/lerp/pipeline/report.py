"""``report.json`` (a stable contract), ``report.md`` and PNG plots of one run: what the runner writes at the end
of every run, and ``lerp report`` on a run folder.

report.json keys (schema 3; schema 2 had no ``learner``): ``task``, ``method``, ``objective``, ``seed``,
``preset``, ``progress_label``, ``demos`` {returns, mean, best, ...}, ``bc`` {mean, std, ...}, ``random``
{mean, std, ...}, ``noise_curve`` [{eta, mean_return, mean_length}], ``reward`` {pref_acc_entire, pref_acc_similar,
corr_synthetic, corr_initial, ... of the reward PPO optimises; raw_* of the raw ensemble mean},
``rl`` {mean, std, mean_length, mean_progress, episodes, timesteps, policy_mode, other_mode {...}},
``curve`` [{timesteps, mean_return}], ``timing`` {stage: seconds}, ``notes`` [str], ``learner`` {algorithm,
n_envs, n_steps, batch_size, n_epochs, learning_rate, net_arch, target_kl, init, init_log_std, critic_warmup,
anchor, anchor_steps}: the settings of the PPO that trained the evaluated policy (``null`` for methods without one,
such as bc and random; absent in schema 2; ``anchor`` and ``anchor_steps`` absent in reports made before them).
A section whose stage has not run is ``null``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from lerp.config import Config  # noqa: E402
from lerp.data import trajectories as tj  # noqa: E402
from lerp.data.quality import data_notes  # noqa: E402
from lerp.envs import family_of, get_task  # noqa: E402
from lerp.io import read_json, save_figure, write_json, write_text  # noqa: E402
from lerp.methods import get_method  # noqa: E402
from lerp.outcome import verdict  # noqa: E402
from lerp.pipeline.helpers import rl_reward_settings, run_reward_metrics  # noqa: E402
from lerp.pipeline.runs import RunFolder  # noqa: E402
from lerp.pipeline.stages import STAGES  # noqa: E402
from lerp.plotting import padded_limits  # noqa: E402

SCHEMA_VERSION = 3


def _maybe(path: Path) -> Any:
    return read_json(path) if path.exists() else None


def build_report(run: RunFolder, cfg: Config) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """report.json's content, and the reward metrics (with their scatter points) it was made from."""
    root = run.root
    for name in STAGES:  # every finished stage the report reads is checked against its checksums first
        if run.is_done(name):
            run.require(name)
    demos = None
    if run.is_done("demos"):
        s = tj.summary(tj.load(root / "demos" / "demos.npz"))
        demos = {k: s[k] for k in ("returns", "mean", "std", "best", "mean_length", "mean_progress")}
    method = get_method(cfg.method)
    reward_stage, policy_stage = method.reward_stage, method.policy_stage
    ev = _maybe(root / "eval" / "eval.json") if run.is_done("eval") else None
    metrics = _reward_metrics(run, cfg, reward_stage) if reward_stage and run.is_done(reward_stage) else None
    reward = None
    if metrics:
        reward = {k: v for k, v in metrics.items() if not k.startswith("points_")}
    rl = None
    if ev is not None:
        pol = (_maybe(root / policy_stage / "policy.json") if policy_stage else None) or {}
        rl = {k: ev["rl"][k] for k in ("mean", "std", "mean_length", "mean_progress", "episodes")}
        rl.update(timesteps=pol.get("timesteps"), policy_mode=ev["policy_mode"])
        other = "rl_deterministic" if ev["policy_mode"] == "stochastic" else "rl_stochastic"
        if other in ev:
            rl["other_mode"] = {"policy_mode": other.removeprefix("rl_"),
                                **{k: ev[other][k] for k in ("mean", "std", "mean_length", "mean_progress")}}
    notes = []
    spec, family = get_task(cfg.task), family_of(cfg.task)
    if demos and rl:
        v = verdict({"task": cfg.task, "demos": demos, "rl": rl})
        if v.startswith("does not beat") or "only by surviving" in v:
            notes.append(f"The learned policy {v}.")
    curve = _maybe(root / "rollouts" / "noise_curve.json") if run.is_done("rollouts") else None
    if demos and curve:  # is there something to rank? (said by the pairs stage as it draws them)
        notes += data_notes(demos["mean"], curve)
    frozen = _maybe(root / "demonstrator" / "demonstrator.json") if run.is_done("demonstrator") else None
    d = cfg.demonstrator
    if demos and frozen and (note := freeze_note(frozen, demos["mean"], d.checkpoint_episodes, d.confirm_episodes)):
        notes.append(note)
    if cfg.demos.max_steps != cfg.eval.max_steps:
        notes.append(f"Demonstrations are capped at {cfg.demos.max_steps} steps and evaluation episodes at "
                     f"{cfg.eval.max_steps}: their returns are not on the same footing.")
    for whose, stage, kept in (("demonstrator's", "demonstrator", "; the checkpoints saved before it were kept"),
                               ("learner's", policy_stage, "")):
        resumed = _maybe(root / stage / "resumed.json") if stage and run.is_done(stage) else None
        if not resumed:
            continue
        notes.append(f"The {whose} PPO was interrupted and went on from its snapshot at "
                     + ", ".join(f"{r['from_timesteps']}" for r in resumed)
                     + f" steps (its environments started new episodes there{kept}; `{stage}/resumed.json`).")
        moved = sorted({k for r in resumed for k in (r.get("stack_changed") or {})})
        if moved:
            notes.append("It went on on another stack than the one that wrote its snapshot (" + ", ".join(moved)
                         + "): the same seed on another stack takes another course.")
    if spec.note:
        notes.append(spec.note)
    timing = {s: t for s in method.stages if (t := run.seconds(s)) is not None}
    stacks = {s: made for s in method.stages if (made := run.stack(s)) is not None}
    if len({json.dumps({k: x for k, x in v.items() if k != "device"}, sort_keys=True) for v in stacks.values()}) > 1:
        notes.append("The stages were made on different stacks (package versions or the CPU differ; `stack` in "
                     "report.json): its numbers are not those of one installation.")
    analysis = _maybe(root / "analysis.json")
    if reward is not None and analysis:  # written by `lerp analyze` (with unseen trajectories)
        reward.update({k: v for k, v in analysis.items() if k.startswith(("corr_", "spearman_", "pref_acc_", "n_"))})
    return {
        "schema_version": SCHEMA_VERSION, "task": cfg.task, "method": cfg.method,
        "objective": cfg.reward.objective if method.objective is not None else None,
        "seed": cfg.seed, "preset": cfg.preset, "progress_label": family.progress_label, "demos": demos,
        "bc": ev["bc"] if ev else None, "random": ev["random"] if ev else None,
        "noise_curve": curve,
        "reward": reward, "rl": rl,
        "curve": _maybe(root / policy_stage / "curve.json") if policy_stage and run.is_done(policy_stage) else None,
        "timing": timing, "stack": stacks, "notes": notes, "learner": learner_settings(cfg),
    }, metrics


def learner_settings(cfg: Config) -> dict[str, Any] | None:
    """The PPO settings of the learner that made the evaluated policy (``report.json``'s ``learner``), or None for
    a method whose policy is not trained by PPO (bc, random). ``init`` is where the learner started (``rl.learner_init``
    as the preset resolved it); a table made of reports whose learners differ says so."""
    if get_method(cfg.method).policy_stage in (None, "bc"):
        return None
    p, rl = cfg.ppo, cfg.rl
    policy = "CnnPolicy" if family_of(cfg.task).image_observations else "MlpPolicy"
    return {"algorithm": "PPO", "policy": policy, "n_envs": p.n_envs, "n_steps": p.n_steps, "batch_size": p.batch_size,
            "n_epochs": p.n_epochs, "learning_rate": p.learning_rate, "net_arch": list(p.net_arch),
            "target_kl": rl.target_kl, "init": rl.learner_init,
            "init_log_std": rl.learner_log_std if rl.learner_init == "bc" else None,
            "critic_warmup": rl.critic_warmup if rl.learner_init == "bc" else 0,
            "anchor": rl.learner_anchor if rl.learner_init == "bc" else 0.0,
            "anchor_steps": rl.learner_anchor_steps if rl.learner_init == "bc" and rl.learner_anchor else None}


def freeze_note(frozen: dict[str, Any], demos_mean: float, episodes: int, confirm: int = 0) -> str | None:
    """A note when the demonstrator passed its freeze test (``demonstrator.json``; with ``confirm`` episodes more
    where the test was confirmed) but its demonstrations average below the target: the test episodes were a lucky
    sample (HalfCheetah-v5 seed 5 at the quick preset: 515 over 3 episodes, target 500, from a checkpoint that runs
    on 6 of 20 starts and flips on its back on the rest; its demonstrations: -317)."""
    target = frozen.get("target_return")
    if not frozen.get("reached_target") or target is None or demos_mean >= target:
        return None
    test, more = f"{frozen['eval_return']:.1f} over {episodes} episodes", "--checkpoint-episodes or --confirm-episodes"
    if "confirmed_return" in frozen:
        test += f", {frozen['confirmed_return']:.1f} over {episodes + confirm} with its confirmation"
        more = "--confirm-episodes"
    return (f"The demonstrator passed its freeze test ({test}, target {target:g}) but its demonstrations average "
            f"{demos_mean:.1f}: the test read a lucky sample of a policy that fails on some starts (more {more} "
            "make it steadier).")


def _reward_metrics(run: RunFolder, cfg: Config, stage: str) -> dict[str, Any] | None:
    """The reward stage's metrics, recomputed when the run's RL settings (which define the reward PPO
    optimises) differ from those they were computed with (e.g. a reward stage copied with --reuse)."""
    metrics = _maybe(run.root / stage / "metrics.json")
    if metrics and metrics.get("rl_reward_settings") != rl_reward_settings(cfg):
        metrics = run_reward_metrics(run, cfg)
    return metrics


def _fmt(x: Any, digits: int = 1) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    return f"{x:.{digits}f}"


def write_markdown(report: dict[str, Any], path: Path) -> None:
    r = report
    lines = [f"# lerp run: {r['task']}, method {r['method']}, seed {r['seed']}, preset {r['preset']}", ""]
    lines += [f"| policy | return (mean +- std) | episode length | {r['progress_label']} |",
              "|---|---|---|---|"]
    rows = [("demonstrations", r["demos"]), ("BC", r["bc"]), ("random", r["random"]),
            (f"PPO on learned reward ({r['method']})", r["rl"])]
    if r["rl"] and r["rl"].get("other_mode"):
        o = r["rl"]["other_mode"]
        rows.append((f"  the same policy, {o['policy_mode']} actions", o))
    for name, s in rows:
        if s:
            lines.append(f"| {name} | {_fmt(s['mean'])} +- {_fmt(s.get('std'))} | {_fmt(s.get('mean_length'), 0)}"
                         f" | {_fmt(s.get('mean_progress'))} |")
    if r["demos"]:
        lines += ["", f"Best demonstration: {_fmt(r['demos']['best'])}."]
    if r["rl"]:
        lines += [f"Learned policy evaluated over {r['rl']['episodes']} episodes, {r['rl']['policy_mode']} "
                  f"actions, after {r['rl']['timesteps']} PPO steps."]
    if r["reward"]:
        rw = r["reward"]
        lines += ["", "## Reward inference", "",
                  "| reward | preference accuracy (entire) | (similar) | corr. synthetic | corr. initial |",
                  "|---|---|---|---|---|"]
        for label, p in (("as PPO optimises it", ""), ("raw ensemble mean", "raw_")):
            if rw.get(f"{p}pref_acc_entire") is not None or not p:
                lines.append(f"| {label} | {_fmt(rw.get(p + 'pref_acc_entire'), 3)} | "
                             f"{_fmt(rw.get(p + 'pref_acc_similar'), 3)} | {_fmt(rw.get(p + 'corr_synthetic'), 3)} | "
                             f"{_fmt(rw.get(p + 'corr_initial'), 3)} |")
    if r["noise_curve"]:
        lines += ["", "## Return by noise level", "", "| eta | mean return | mean length |", "|---|---|---|"]
        lines += [f"| {c['eta']:.2f} | {c['mean_return']:.1f} | {c['mean_length']:.0f} |" for c in r["noise_curve"]]
    if r["notes"]:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in r["notes"]]
    lines += ["", "## Time per stage (s)", "", "| stage | seconds |", "|---|---|"]
    lines += [f"| {k} | {v:.0f} |" for k, v in r["timing"].items()]
    stacks = list(r.get("stack", {}).values())
    if stacks:  # the learner's stack (the last stage's), as the reader most often needs it
        lines += ["", "Made with " + ", ".join(f"{k} {v}" for k, v in stacks[-1].items() if k != "device") + "."]
        off_cpu: dict[str, list[str]] = {}  # the device of each stage is its own (the stages' networks: --device)
        for stage, made in r.get("stack", {}).items():
            if made.get("device", "cpu") != "cpu":
                off_cpu.setdefault(made["device"], []).append(stage)
        lines += [f"On {device}: {', '.join(names)}." for device, names in off_cpu.items()]
    lines += ["", "Plots: `learning_curve.png`, `noise_curve.png`, `reward_scatter.png`."]
    write_text(path, "\n".join(lines) + "\n")


def write_plots(report: dict[str, Any], root: Path, points: dict[str, Any] | None = None) -> None:
    r = report
    if r["curve"]:
        fig, ax = plt.subplots(figsize=(6, 4))
        xs = [c["timesteps"] for c in r["curve"]]
        ys = [c["mean_return"] for c in r["curve"]]
        ax.plot(xs, ys, marker="o", label=f"PPO on learned reward ({r['method']})")
        if r["demos"]:
            ax.axhline(r["demos"]["mean"], color="k", ls="--", label="demonstrations (mean)")
            ax.axhline(r["demos"]["best"], color="gray", ls=":", label="demonstrations (best)")
        ax.set_xlabel("PPO steps")
        ax.set_ylabel("ground-truth return")
        ax.set_title(f"{r['task']}: learning curve")
        levels = [r["demos"]["mean"], r["demos"]["best"]] if r["demos"] else []
        ax.set_ylim(*padded_limits([*ys, *levels]))  # the demonstrations' lines inside the frame, not on it
        ax.legend(fontsize=8)
        fig.tight_layout()
        save_figure(fig, root / "learning_curve.png")
        plt.close(fig)
    if r["noise_curve"]:
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.errorbar([c["eta"] for c in r["noise_curve"]], [c["mean_return"] for c in r["noise_curve"]],
                    yerr=[c.get("std_return", 0) for c in r["noise_curve"]], marker="o", capsize=2)
        ax.set_xlabel("noise level eta")
        ax.set_ylabel("ground-truth return of pi_eta")
        ax.set_title(f"{r['task']}: return vs noise (BC + eq. 10)")
        fig.tight_layout()
        save_figure(fig, root / "noise_curve.png")
        plt.close(fig)
    if points:
        plot_reward_scatter(points, f"{r['task']}: learned reward ({r['method']})", root / "reward_scatter.png")


def plot_reward_scatter(metrics: dict[str, Any], title: str, path: Path) -> None:
    """Predicted against true return per trajectory for the synthetic, initial and unseen sets."""
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, marker in (("synthetic", "o"), ("initial", "s"), ("unseen", "^")):  # "better" lies within unseen
        pts = metrics.get(f"points_{name}")
        if pts and pts["true"]:
            ax.scatter(pts["true"], pts["predicted"], marker=marker, s=16,
                       label=f"{name} (r = {_fmt(metrics.get(f'corr_{name}'), 2)})")
    ax.set_xlabel("true return")
    ax.set_ylabel("predicted return")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def write_report(run: RunFolder, cfg: Config) -> dict[str, Any]:
    """Write report.json, report.md and the plots into the run folder; return the report."""
    report, points = build_report(run, cfg)
    write_json(run.root / "report.json", report)
    write_markdown(report, run.root / "report.md")
    write_plots(report, run.root, points)
    return report
