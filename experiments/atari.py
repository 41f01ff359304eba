"""Atari at the quick preset.

    python -m experiments.atari tables --out DIR RUN... [--collect]
    python -m experiments.atari ppo-curves --out DIR EXPLORATION_RUNS...
    python -m experiments.atari reward-transforms RUN... [--out FILE.md]
    python -m experiments.atari cnn-spread RUN... --out DIR [--every K]

``tables``: per seed the demonstrations' mean and best, BC, random, LERP and D-REX (stochastic, the deterministic
mode in brackets) and whether LERP beats the demonstrations; per run the learned reward's test-pair accuracy and
correlation with the score, the step the demonstrator froze at (its ``demonstrator/demonstrator.json``, where the
run folder has one), the PPO steps and the wall time per stage. Writes DIR/tables.md; ``--collect`` copies each
report.json under DIR/runs/.

``ppo-curves``: PPO on the true score, each checkpoint's score, from the demonstrator stages of exploration runs
(``lerp run --task ALE/<Game>-v5 --preset quick --seed 0 --until demonstrator --target-return none
--demonstrator-steps N --checkpoint-every 25600 --out DIR/<Game>``): DIR/ppo-true-score.{json,md,png}. A run
whose demonstrator is unfinished (interrupted, or still training) gives its snapshot's checkpoints so far.

``reward-transforms``: which RL-time transformation of a learned Atari reward ranks what it should, offline, per
run: for each transformation of the members' outputs (D-REX's sigmoid of the raw output, the raw output, divided
by its training std, standardised on the training data, the sigmoid of the standardised output) the
Pearson/Spearman correlation of the per-episode learned return with the score on the held-out rollouts and on the
demonstrations, and the accuracy on the test pairs. Reads the run folders' models; nothing is trained.

``cnn-spread``: whether the CNN of each demonstrator checkpoint (PPO on the true score) still tells frames apart: over
600 frame stacks of random play, the spread of its value and of its policy logits and the share of its features that
fire on some frame: DIR/cnn-spread.{md,json}.
"""

from __future__ import annotations

import argparse
import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from experiments.common import beats, emit, method_of, reports, run_name
from lerp.io import read_json


def tables(runs: list[Path], out: Path, collect: bool = False) -> str:
    found = reports(runs)
    for r in found:
        run = Path(r["_path"])
        frozen = run / "demonstrator" / "demonstrator.json"
        r["frozen_at"] = str(read_json(frozen)["timesteps"]) if frozen.exists() else "n/a"
        dest = out / "runs" / run.name / "report.json"
        if collect and (run / "report.json").resolve() != dest.resolve():
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(run / "report.json", dest)
    by_seed: dict[int, dict[str, dict[str, Any]]] = {}
    for r in found:
        by_seed.setdefault(int(r["seed"]), {})[method_of(r)] = r
    lines = ["| seed | demonstrations mean (best) | BC | random | LERP (deterministic) | D-REX (deterministic) "
             "| LERP beats demos |", "|---|---|---|---|---|---|---|"]
    for seed in sorted(by_seed):
        runs_of = by_seed[seed]
        base = runs_of.get("lerp") or next(iter(runs_of.values()))
        d = base["demos"]

        def cell(m: str, runs_of: dict[str, dict[str, Any]] = runs_of) -> str:
            if m not in runs_of:
                return "not run"
            rl = runs_of[m]["rl"]
            return f"{rl['mean']:.0f} +- {rl['std']:.0f} ({rl['other_mode']['mean']:.0f})"

        beat = ("yes" if beats(runs_of["lerp"]) else "no") if "lerp" in runs_of else "-"
        lines.append(f"| {seed} | {d['mean']:.0f} ({d['best']:.0f}) | {base['bc']['mean']:.0f} | "
                     f"{base['random']['mean']:.0f} | {cell('lerp')} | {cell('drex')} | {beat} |")
    lines += ["", "| run | test-pair accuracy | corr. synthetic | demonstrator frozen at (steps) | "
              "PPO steps | wall time per stage (s) | total (min) |", "|---|---|---|---|---|---|---|"]
    for r in sorted(found, key=run_name):
        rew = r["reward"]
        acc = rew.get("pref_acc_entire", rew.get("preference_accuracy", float("nan")))
        corr = rew.get("corr_synthetic", float("nan"))
        t = r["timing"]
        stages = ", ".join(f"{k} {v:.0f}" for k, v in t.items() if v >= 1)
        lines.append(f"| {run_name(r)} | {acc:.3f} | {corr:.3f} | {r['frozen_at']} | {r['rl']['timesteps']} | "
                     f"{stages} | {sum(t.values()) / 60:.0f} |")
    lines += ["", "Returns are full games (10 evaluation games a policy, stochastic; the deterministic mode in "
              "brackets, +- the std over the games); the score is also the progress measure, so "
              "`lerp.outcome.beats_with_progress` is the score above the demonstrations' mean. Demonstrator "
              "frozen at: from the run folder's `demonstrator/demonstrator.json` (n/a where only the report is kept)."]
    return "\n".join(lines) + "\n"


def ppo_curves(dirs: list[Path], out: Path) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    curves, scored = {}, {}
    for runs in dirs:
        for run in sorted(p for p in runs.iterdir() if (p / "config.json").is_file()):
            info, snapshot = run / "demonstrator" / "demonstrator.json", run / ".demonstrator.snapshot" / "state.json"
            if info.is_file():
                checkpoints, unfinished = read_json(info)["checkpoints"], ""
            elif snapshot.is_file():  # interrupted or still training: its checkpoints so far
                state = read_json(snapshot)
                checkpoints = state["kept"]["checkpoints"]["saved"]
                unfinished = f"; unfinished, snapshot at {state['timesteps'] // 1000}k steps"
            else:
                continue
            game = run.name
            d = read_json(run / "config.json")["demonstrator"]
            cap = d.get("checkpoint_max_steps", 1000)
            scored[game] = (f"{d.get('checkpoint_episodes', 3)} full games" if cap >= 27_000
                            else f"{d.get('checkpoint_episodes', 3)} games, first {cap} steps") + unfinished
            curves[game] = [{"timesteps": c["timesteps"], "score": c["eval_return"]} for c in checkpoints]
    (out / "ppo-true-score.json").write_text(json.dumps({"scored_over": scored, "curves": curves}, indent=1) + "\n")
    fig, ax = plt.subplots(figsize=(6, 4))
    for game, rows in curves.items():
        ax.plot([r["timesteps"] / 1000 for r in rows], [r["score"] for r in rows], "o-",
                label=f"{game} ({scored[game]})")
    ax.set_xlabel("PPO agent steps (thousands)")
    ax.set_ylabel("score of a checkpoint")
    # scores span decades on most games; Pong's are negative, hence a linear band around 0
    if min(r["score"] for rows in curves.values() for r in rows) > 0:
        ax.set_yscale("log")
    else:
        ax.set_yscale("symlog", linthresh=30)
    ax.set_title("PPO on the true score, seed 0 (quick preset's PPO)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "ppo-true-score.png", dpi=100)
    plt.close(fig)
    steps = sorted({r["timesteps"] for rows in curves.values() for r in rows})  # runs may checkpoint on other grids
    lines = ["| game | scored over | " + " | ".join(f"{t // 1000}k" for t in steps) + " |",
             "|---|---|" + "---|" * len(steps)]
    for game, rows in curves.items():
        at = {r["timesteps"]: _score(r["score"]) for r in rows}
        lines.append(f"| {game} | {scored[game]} | " + " | ".join(at.get(t, "") for t in steps) + " |")
    text = "\n".join(lines) + "\n"
    (out / "ppo-true-score.md").write_text(text)
    return text


def _score(score: float) -> str:
    """A checkpoint's mean score: a decimal where scores are small (Pong's -21..21), none where they are large."""
    return f"{score:.1f}" if abs(score) < 100 else f"{score:.0f}"


def _transform(norm: Callable[[np.ndarray, bool], np.ndarray]) -> Callable[[np.ndarray], np.ndarray]:
    """The members' outputs as the normaliser gives them to PPO (frozen statistics)."""
    return lambda m: norm(m, False)


def reward_transforms(runs: list[Path]) -> str:
    from lerp.analysis.metrics import correlation, snippet_sums
    from lerp.data import trajectories as tj
    from lerp.data.pairs import PairSet
    from lerp.envs import task_spaces
    from lerp.rewards.model import RewardModel
    from lerp.rewards.normalizers import get_normalizer

    names = {"sigmoid": "sigmoid", "none": "none", "scale": "scale", "fixed": "fixed",
             "sigmoid of fixed": "sigmoid-fixed"}
    lines = ["| run | transformation | corr. synthetic (Pearson / Spearman) | corr. initial (Pearson / Spearman) "
             "| test-pair accuracy |", "|---|---|---|---|---|"]
    for folder in runs:
        cfg = read_json(folder / "config.json")
        spaces = task_spaces(cfg["task"])
        model = RewardModel.load(folder / "reward")
        held = tj.load(folder / "rollouts" / "heldout.npz", *spaces)
        demos = tj.load(folder / "demos" / "demos.npz", *spaces)
        test = PairSet.from_arrays(tj.read_npz(folder / "pairs" / "pairs.npz"), "test_")
        members = {id(t): model.predict_members_traj(t) for t in [*held, *demos]}
        transforms = {label: _transform(get_normalizer(name, model)) for label, name in names.items()}
        for name, f in transforms.items():
            step = {k: f(m).mean(0) for k, m in members.items()}
            cells = []
            for trajs in (held, demos):
                c = correlation([float(step[id(t)].sum()) for t in trajs], [t.ret for t in trajs])
                cells.append(f"{c['pearson']:.3f} / {c['spearman']:.3f}")
            better, worse = snippet_sums([step[id(t)] for t in held], test)
            lines.append(f"| {folder.name} (seed {cfg['seed']}) | {name} | {cells[0]} | {cells[1]} "
                         f"| {np.mean(better > worse):.3f} |")
    return "\n".join(lines) + "\n"


def cnn_spread(runs: list[Path], frames: int = 600, every: int = 1) -> tuple[str, dict[str, Any]]:
    """How much a PPO checkpoint's Nature CNN still tells frames apart: over ``frames`` frame stacks of random play
    (seed 0), the spread (sample std) of the value head's output, the mean over actions of the policy logits'
    spread, and the share of the 512 features that are positive on some frame. A CNN whose ReLUs died gives one
    value and one action distribution for every frame (a spread of 0)."""
    import torch

    from lerp.envs.atari import game_of, preprocessed
    from lerp.policies import PPOPolicy

    rows, data = [], {}
    for run in runs:
        game = game_of(read_json(run / "config.json")["task"])
        env = preprocessed(game)
        rng = np.random.default_rng(0)
        obs, _ = env.reset(seed=0)
        stacks = []
        for _ in range(frames):
            obs, _, term, trunc, _ = env.step(int(rng.integers(env.action_space.n)))
            stacks.append(np.asarray(obs))
            if term or trunc:
                obs, _ = env.reset()
        x = torch.as_tensor(np.stack(stacks))
        folder = run / "demonstrator" / "checkpoints"
        if not folder.is_dir():  # a run still training: its latest snapshot's checkpoints
            folder = run / ".demonstrator.snapshot" / "checkpoints"
        points = []
        for ckpt in sorted(folder.glob("step_*"))[::every]:
            policy = PPOPolicy.load(ckpt).policy
            with torch.no_grad():
                features = policy.extract_features(policy.obs_to_tensor(x.numpy())[0])
                value, logits = policy.value_net(features), policy.action_net(features)
            points.append({"timesteps": int(ckpt.name.removeprefix("step_")),
                           "value_spread": float(value.std()), "logit_spread": float(logits.std(0).mean()),
                           "features_alive": float((features > 0).any(0).float().mean())})
        data[run.name] = points
        rows += [f"| {run.name} | {p['timesteps'] // 1000}k | {p['value_spread']:.4f} | {p['logit_spread']:.4f} | "
                 f"{p['features_alive']:.2f} |" for p in points]
    head = ["| run | checkpoint | value spread | logit spread | features alive |", "|---|---|---|---|---|"]
    return "\n".join(head + rows) + "\n", data


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m experiments.atari", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    t = sub.add_parser("tables", help="per seed and per run tables of Atari runs")
    t.add_argument("runs", nargs="+", type=Path)
    t.add_argument("--out", type=Path, required=True, help="folder for tables.md")
    t.add_argument("--collect", action="store_true", help="copy each report.json under OUT/runs/")
    c = sub.add_parser("ppo-curves", help="PPO on the true score, from exploration runs' demonstrator stages")
    c.add_argument("dirs", nargs="+", type=Path)
    c.add_argument("--out", type=Path, required=True)
    w = sub.add_parser("reward-transforms", help="RL-time transformations of learned rewards, offline")
    w.add_argument("runs", nargs="+", type=Path)
    w.add_argument("--out", type=Path, default=None)
    n = sub.add_parser("cnn-spread", help="how much PPO checkpoints' CNNs tell random-play frames apart")
    n.add_argument("runs", nargs="+", type=Path, help="run folders with a demonstrator stage (finished or training)")
    n.add_argument("--every", type=int, default=1, help="every this many-th checkpoint")
    n.add_argument("--out", type=Path, required=True, help="folder for cnn-spread.md and cnn-spread.json")
    args = ap.parse_args(argv)
    if args.command == "tables":
        text = tables(args.runs, args.out, args.collect)
        emit(text, args.out / "tables.md")
    elif args.command == "ppo-curves":
        ppo_curves(args.dirs, args.out)
    elif args.command == "cnn-spread":
        text, data = cnn_spread(args.runs, every=args.every)
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "cnn-spread.json").write_text(json.dumps(data, indent=1) + "\n")
        emit(text, args.out / "cnn-spread.md")
    else:
        emit(reward_transforms(args.runs), args.out)


if __name__ == "__main__":
    main()
