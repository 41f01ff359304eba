"""HalfCheetah-v5 postures: which runs are upside down, and where a collapsed learner's posture lies in its run's
noise rollouts. Offline, from run folders (their saved policies, reward models and rollouts); nothing is trained.

    python -m experiments.posture upside-down RUN... [--out FILE.md]
    python -m experiments.posture stall RUN... [--out FILE.md]
    python -m experiments.posture distance RUN... [--out FILE.md]
    python -m experiments.posture held-noise RUN... [--out FILE.md]

``upside-down``: HalfCheetah's observation holds the torso's pitch (``obs[1]``, 0 at a reset: upright); a cheetah
is upside down where cos(pitch) < 0. Per run the fraction of steps (after the first 100) upside down in the
demonstrations, in BC's training rollouts at the lowest noise level and in the learner's episodes (2 stochastic
episodes, seed 123), beside the learner's return and whether it beats the demonstrations with their progress;
then per seed across the runs given (a base and its redraws).

``stall``: the learner's mean posture (pitch and the six joint angles, standardised as the reward's inputs; two
stochastic episodes, seed 321) and, for each noise level of the run's rollouts, the share of states within a
distance of 1 of it, their true return and the mean |z| of the joint velocities. ``distance``: the distance of
every training-rollout state to that posture (minimum, 1%, 10% and 50% quantiles). ``held-noise``: BC's rollouts
with each uniform action held for 1, 10 or 30 steps (``--noise-hold``; 3 episodes a level, seed 5), scored as
``stall`` does.
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from experiments.common import beats, emit
from lerp.analysis.summary import load_reports

TASK = "HalfCheetah-v5"
POSTURE = slice(1, 8)  # the root's pitch and the six joint angles of HalfCheetah-v5's observation
JOINT_VELOCITIES = slice(11, 17)
LEVELS = (0.0, 0.05, 0.1, 0.2, 0.5, 0.95)
HELD_LEVELS = (0.0, 0.1, 0.3, 0.5, 0.75, 0.95)
HOLDS = (1, 10, 30)


def upside_down_share(trajs: list[Any]) -> float:
    """Fraction of the steps after the 100th with the torso upside down."""
    pitch = np.concatenate([t.obs[100:, 1] for t in trajs if len(t.obs) > 100] or [np.zeros(0)])
    return float(np.mean(np.cos(pitch) < 0)) if len(pitch) else float("nan")


def upside_down(runs: list[Path]) -> str:
    from lerp.data.rollouts import collect
    from lerp.pipeline.runs import RunFolder
    from lerp.pipeline.stages import load_demos, load_rollouts
    from lerp.policies import PPOPolicy

    rows = []
    for run in runs:
        if not (run / "report.json").exists():
            continue
        (r,) = load_reports([run])
        rf = RunFolder(run, r["task"], r["seed"])
        rollouts = load_rollouts(rf)
        low = min(t.eta for t in rollouts)
        learner = collect(r["task"], PPOPolicy.load(run / "rl", deterministic=False), 2, seed=123, max_steps=1000)
        rows.append({"run": str(run), "seed": r["seed"], "demos": upside_down_share(load_demos(rf)),
                     "bc0": upside_down_share([t for t in rollouts if t.eta == low]),
                     "learner": upside_down_share(learner), "return": r["rl"]["mean"],
                     "progress": r["rl"]["mean_progress"], "beats": beats(r)})
    lines = ["| run | seed | demonstrations upside down | BC's eta-0 rollouts upside down | learner upside down | "
             "learner return, m | beats |", "|---|---|---|---|---|---|---|"]
    lines += [f"| {w['run']} | {w['seed']} | {w['demos']:.2f} | {w['bc0']:.2f} | {w['learner']:.2f} | "
              f"{w['return']:.0f}, {w['progress']:.1f} | {'yes' if w['beats'] else 'no'} |" for w in rows]
    by_seed: dict[int, list[dict[str, Any]]] = defaultdict(list)
    for w in rows:
        by_seed[w["seed"]].append(w)

    def fmt(xs: list[float]) -> str:
        return f"{np.mean(xs):.2f}" if xs else "-"

    lines += ["", "| seed | demonstrations upside down | BC's eta-0 rollouts upside down | runs | beat | "
              "learners upside down among those that beat / that do not |", "|---|---|---|---|---|---|"]
    for seed, ws in sorted(by_seed.items()):
        won = [w["learner"] for w in ws if w["beats"]]
        lost = [w["learner"] for w in ws if not w["beats"]]
        lines.append(f"| {seed} | {ws[0]['demos']:.2f} | {ws[0]['bc0']:.2f} | {len(ws)} | {len(won)} | "
                     f"{fmt(won)} / {fmt(lost)} |")
    won_all = [w["learner"] for w in rows if w["beats"]]
    lost_all = [w["learner"] for w in rows if not w["beats"]]
    lines += ["", f"All runs: {len(rows)}; learners upside down (mean fraction of steps) among the {len(won_all)} that "
              f"beat: {fmt(won_all)}; among the {len(lost_all)} that do not: {fmt(lost_all)}."]
    return "\n".join(lines) + "\n"


def learner_pose(folder: Path) -> tuple[np.ndarray, np.ndarray, list[Any], np.ndarray]:
    """The reward's input mean and std, two stochastic episodes of the run's saved learner, and its mean posture
    in those standardised coordinates."""
    from lerp.data.rollouts import collect
    from lerp.policies import PPOPolicy
    from lerp.rewards.model import RewardModel

    model = RewardModel.load(folder / "reward")
    mean, std = model.in_mean.numpy(), model.in_std.numpy()
    episodes = collect(TASK, PPOPolicy.load(folder / "rl", deterministic=False), 2, seed=321)
    return mean, std, episodes, np.concatenate([(t.obs - mean) / std for t in episodes])[:, POSTURE].mean(0)


def level_cell(trajs: list[Any], mean: np.ndarray, std: np.ndarray, pose: np.ndarray) -> str:
    """One level's cell: the share of states within distance 1 of ``pose``, the mean true return and the mean
    |z| of the joint velocities."""
    if not trajs:
        return "-"
    z = np.concatenate([(t.obs - mean) / std for t in trajs])
    near = float((np.linalg.norm(z[:, POSTURE] - pose, axis=1) < 1.0).mean())
    return f"{near:.2f} / {np.mean([t.ret for t in trajs]):.0f} / {np.abs(z[:, JOINT_VELOCITIES]).mean():.2f}"


def stall(runs: list[Path]) -> str:
    from lerp.data import trajectories as tj
    from lerp.envs import task_spaces

    spaces = task_spaces(TASK)
    lines = ["| run | learner: true return, m, joint-velocity abs(z) | "
             + " | ".join(f"eta {e:g}: near / return / vel" for e in LEVELS) + " |", "|---|---|" + "---|" * len(LEVELS)]
    for folder in runs:
        mean, std, episodes, pose = learner_pose(folder)
        z_learner = np.concatenate([(t.obs - mean) / std for t in episodes])
        by_eta: dict[float, list[Any]] = {}
        for t in tj.load(folder / "rollouts" / "rollouts.npz", *spaces):
            by_eta.setdefault(round(float(t.eta), 3), []).append(t)
        cells = [level_cell(by_eta.get(eta, []), mean, std, pose) for eta in LEVELS]
        lines.append(f"| {folder.parent.name}/{folder.name} | {np.mean([t.ret for t in episodes]):.0f}, "
                     f"{np.mean([t.progress for t in episodes]):.1f}, "
                     f"{np.abs(z_learner[:, JOINT_VELOCITIES]).mean():.2f} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def distance(runs: list[Path]) -> str:
    from lerp.data import trajectories as tj
    from lerp.envs import task_spaces

    lines = ["| run | posture, raw (pitch, 6 joints, rad) | posture, z | distance: min / 1% / 10% / 50% |",
             "|---|---|---|---|"]
    for folder in runs:
        mean, std, episodes, pose = learner_pose(folder)
        raw = np.concatenate([t.obs for t in episodes])[:, POSTURE].mean(0)
        rollouts = tj.load(folder / "rollouts" / "rollouts.npz", *task_spaces(TASK))
        z = np.concatenate([(t.obs - mean) / std for t in rollouts])[:, POSTURE]
        d = np.linalg.norm(z - pose, axis=1)
        q = np.quantile(d, [0.01, 0.1, 0.5])
        lines.append(f"| {folder.parent.name}/{folder.name} | {', '.join(f'{x:.2f}' for x in raw)} | "
                     f"{', '.join(f'{x:.2f}' for x in pose)} | {d.min():.2f} / {q[0]:.2f} / {q[1]:.2f} / {q[2]:.2f} |")
    return "\n".join(lines) + "\n"


def held_noise(runs: list[Path]) -> str:
    from lerp.data.rollouts import noise_rollouts
    from lerp.policies import BCPolicy

    lines = ["| run | hold | " + " | ".join(f"eta {e:g}: near / return / vel" for e in HELD_LEVELS) + " |",
             "|---|---|" + "---|" * len(HELD_LEVELS)]
    for folder in runs:
        mean, std, _, pose = learner_pose(folder)
        bc = BCPolicy.load(folder / "bc")
        for hold in HOLDS:
            trajs = noise_rollouts(TASK, bc, HELD_LEVELS, 3, seed=5, hold=hold)
            cells = [level_cell([t for t in trajs if t.eta == eta], mean, std, pose) for eta in HELD_LEVELS]
            lines.append(f"| {folder.parent.name}/{folder.name} | {hold} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m experiments.posture", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    fns = {"upside-down": upside_down, "stall": stall, "distance": distance, "held-noise": held_noise}
    for name in fns:
        p = sub.add_parser(name)
        p.add_argument("runs", nargs="+", type=Path)
        p.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    emit(fns[args.command](args.runs), args.out)


if __name__ == "__main__":
    main()
