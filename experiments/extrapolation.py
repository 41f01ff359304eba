"""How a HalfCheetah reward ranks better agents (trajectories above the run's best demonstration), offline.

    python -m experiments.extrapolation parts --unseen UNSEEN.npz RUN... [--out FILE.md]
    python -m experiments.extrapolation features --unseen UNSEEN.npz RUN... [--out FILE.md]

``parts``: per run, the Pearson correlation of the per-episode learned return with the true return on the better
agents, for the reward PPO optimised and with its parts taken away one at a time: the control penalty c |a|^2,
the clamp of each input to its training range (``reward.clip_inputs``), both.

``features``: per run, the same correlation for the raw ensemble mean (no control penalty) with one group of the
reward's inputs held at the demonstrations' mean, so that the reward reads the other groups only: posture (root
height, pitch and the six joint angles, obs 0-7), body velocity (forward and vertical velocity and pitch rate, obs
8-10), joint velocities (obs 11-16).

Both read the run folders' reward models and demonstrations and the better agents' trajectories (an .npz with
true rewards, e.g. a run's ``unseen/unseen.npz``); nothing is retrained. The last row is mean +- sample std over
the runs.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from experiments.common import emit
from lerp.analysis import stats

TASK = "HalfCheetah-v5"
VARIANTS = ("as PPO saw it", "no control penalty", "no input clamp", "neither")
GROUPS = {"posture": slice(0, 8), "body velocity": slice(8, 11), "joint velocities": slice(11, 17)}


def _summary_row(rows: list[list[float]], blanks: int = 1) -> str:
    cells = [stats.format_mean_std(list(col), 2) for col in zip(*rows, strict=True)]
    return "| mean +- std |" + " |" * blanks + " " + " | ".join(cells) + " |"


def learned_returns(model: Any, cfg: Any, trajs: list[Any], variant: str) -> list[float]:
    """Each trajectory's learned return under the reward as PPO saw it, or with parts of it taken away."""
    import torch

    from lerp.envs import task_spaces
    from lerp.pipeline.stages import ctrl_cost
    from lerp.rewards.normalizers import LearnedReward

    if variant in ("no input clamp", "neither"):
        model.in_lo.fill_(-torch.inf)
        model.in_hi.fill_(torch.inf)
    c = 0.0 if variant in ("no control penalty", "neither") else ctrl_cost(cfg)
    reward = LearnedReward(model, cfg.rl.reward_norm, c, task_spaces(cfg.task)[1], cfg.rl.ensemble_penalty)
    return [reward.trajectory_return(t) for t in trajs]


def parts(runs: list[Path], unseen: Path) -> str:
    from lerp.analysis.metrics import correlation
    from lerp.config import from_dict
    from lerp.data import trajectories as tj
    from lerp.envs import task_spaces
    from lerp.rewards.model import RewardModel

    lines = ["| run | better trajectories | " + " | ".join(VARIANTS) + " |", "|---|---|" + "---|" * len(VARIANTS)]
    rows = []
    for folder in runs:
        cfg = from_dict(json.loads((folder / "config.json").read_text()))
        trajs = tj.load(unseen, *task_spaces(cfg.task))
        best = max(t.ret for t in tj.load(folder / "demos" / "demos.npz", *task_spaces(cfg.task)))
        better = [t for t in trajs if t.ret > best]
        cells = [correlation(learned_returns(RewardModel.load(folder / "reward"), cfg, better, v),
                             [t.ret for t in better])["pearson"] for v in VARIANTS]
        rows.append(cells)
        lines.append(f"| {folder.name} | {len(better)} | " + " | ".join(f"{c:.2f}" for c in cells) + " |")
    lines.append(_summary_row(rows))
    return "\n".join(lines) + "\n"


def features(runs: list[Path], unseen: Path) -> str:
    from lerp.analysis.metrics import correlation
    from lerp.data import trajectories as tj
    from lerp.envs import task_spaces
    from lerp.rewards.model import RewardModel

    spaces = task_spaces(TASK)
    trajs = tj.load(unseen, *spaces)
    # each variant: its name and the groups held at the demonstrations' mean
    variants = [("all inputs", ()), *((f"{g} held", (g,)) for g in GROUPS),
                *((f"{g} only", tuple(o for o in GROUPS if o != g)) for g in GROUPS)]
    lines = ["| run | better agents | " + " | ".join(name for name, _ in variants) + " |",
             "|---|---|" + "---|" * len(variants)]
    rows = []
    for folder in runs:
        model = RewardModel.load(folder / "reward")
        demos = tj.load(folder / "demos" / "demos.npz", *spaces)
        mean = np.concatenate([d.obs for d in demos]).mean(0)
        better = [t for t in trajs if t.ret > max(d.ret for d in demos)]
        true = [t.ret for t in better]
        states = np.concatenate([t.obs[1:] for t in better])  # every better agent's s_{t+1}, predicted at once
        starts = np.cumsum([0] + [len(t) for t in better[:-1]])
        cells = []
        for _, held in variants:
            obs = states.copy()
            for g in held:
                obs[:, GROUPS[g]] = mean[GROUPS[g]]
            pred = np.add.reduceat(model.predict(obs).astype(np.float64), starts)
            cells.append(correlation(list(pred), true)["pearson"])
        rows.append(cells)
        lines.append(f"| {folder.parent.name}/{folder.name} | {len(better)} | " + " | ".join(f"{c:.2f}" for c in cells)
                     + " |")
    lines.append(_summary_row(rows))
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m experiments.extrapolation", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    for name, help_ in (("parts", "the reward with its control penalty and input clamp taken away"),
                        ("features", "the reward with one group of its inputs held at the demonstrations' mean")):
        p = sub.add_parser(name, help=help_)
        p.add_argument("runs", nargs="+", type=Path)
        p.add_argument("--unseen", required=True, type=Path, help="better agents' trajectories (.npz, true rewards)")
        p.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    emit((parts if args.command == "parts" else features)(args.runs, args.unseen), args.out)


if __name__ == "__main__":
    main()
