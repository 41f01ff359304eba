"""How steady is a frozen demonstrator? Per run: the freeze test's reading (``demonstrator/demonstrator.json``), the
demonstrations' returns, and the frozen checkpoint played again on N fresh starts in the demonstrations' policy
mode, with the share of episodes above the target. Reads the run folders; nothing is retrained.

    python -m experiments.freeze_check RUN... [--episodes 20] [--out FILE.md]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from experiments.common import emit
from lerp.io import read_json


def table(runs: list[Path], episodes: int, seed: int) -> str:
    import torch

    from lerp.data import trajectories as tj
    from lerp.data.rollouts import collect
    from lerp.envs import task_spaces
    from lerp.policies import PPOPolicy

    torch.set_num_threads(1)
    lines = [f"| run | frozen at (steps) | freeze test (episodes) | target | demonstrations mean (returns) | "
             f"replayed mean +- std over {episodes} | share above target |", "|---|---|---|---|---|---|---|"]
    for folder in runs:
        cfg = read_json(folder / "config.json")
        frozen = read_json(folder / "demonstrator" / "demonstrator.json")
        demos = tj.load(folder / "demos" / "demos.npz", *task_spaces(cfg["task"]))
        policy = PPOPolicy.load(folder / "demonstrator" / frozen["demonstrator"],
                                deterministic=cfg["demos"]["deterministic"])
        trajs = collect(cfg["task"], policy, episodes, seed=seed, max_steps=cfg["demos"]["max_steps"])
        rets = np.array([t.ret for t in trajs])
        target = frozen["target_return"]
        share = f"{np.mean(rets >= target):.2f}" if target is not None else "-"
        d = [t.ret for t in demos]
        lines.append(f"| {folder.name} | {frozen['timesteps']} | {frozen['eval_return']:.0f} "
                     f"({cfg['demonstrator'].get('checkpoint_episodes', 3)}) | {target} | {np.mean(d):.0f} "
                     f"({', '.join(f'{x:.0f}' for x in d)}) | {rets.mean():.0f} +- {rets.std(ddof=1):.0f} | {share} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m experiments.freeze_check", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=20_000, help="first start's seed (not a seed the runs used)")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    emit(table(args.runs, args.episodes, args.seed), args.out)


if __name__ == "__main__":
    main()
