"""Where a PPO step on the learned reward goes: cProfile of ``train_ppo`` with the quick preset's settings.

Prints the share of the wall time spent in the MuJoCo steps, the policy's forward pass while collecting,
the learned reward (and its wrapper), VecNormalize, PPO's update, the learning-curve evaluations, and the
rest (SB3's per-step Python), from one profiled run. No ratio: this is a profile, not a benchmark.

    python benchmarks/profile_rl.py [--task HalfCheetah-v5] [--steps 40960]
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import tempfile
import time
from pathlib import Path

import numpy as np

from lerp.algorithms.ppo import train_ppo
from lerp.config import PPOConfig
from lerp.envs import task_spaces
from lerp.rewards.model import RewardModel

# (label, "file:function" keys in the profile: gymnasium's step or the lean one); cumulative times, so parts nest
PARTS = [
    ("MuJoCo physics (env.step, or the lean step's simulator loop)", "mujoco_env.py:do_simulation|mujoco.py:_simulate"),
    ("task envs incl. wrappers (the vectorised env's step)", "ppo.py:step_wait|batch.py:step_wait"),
    ("learned reward (LearnedReward)", "normalizers.py:__call__"),
    ("reward wrapper (RewardVecEnv.step_wait)", "vecenv.py:step_wait"),
    ("VecNormalize (step_wait)", "vec_normalize.py:step_wait"),
    ("policy forward while collecting", "policies.py:forward"),
    ("rollout collection (all of it)", "on_policy_algorithm.py:collect_rollouts"),
    ("PPO update (train)", "ppo.py:train"),
    ("learning-curve evaluations", "ppo.py:evaluate"),
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--task", default="HalfCheetah-v5")
    ap.add_argument("--steps", type=int, default=40_960)
    ap.add_argument("--top", type=int, default=0, help="also print the N functions with the most own time")
    args = ap.parse_args()
    obs_space, act_space = task_spaces(args.task)
    d = obs_space.shape[0]
    model = RewardModel(d, act_space.shape[0], (256, 256), 3, False, np.zeros(d), np.ones(d))
    prof = cProfile.Profile()
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        prof.enable()
        train_ppo(args.task, PPOConfig(), args.steps, seed=0, out=Path(tmp), model=model, ctrl_cost=0.1,
                  eval_every=args.steps // 2, eval_episodes=1, desc="profile")
        prof.disable()
        wall = time.perf_counter() - start
    st = pstats.Stats(prof)
    cum: dict[str, float] = {}
    for (file, _line, func), (_cc, _nc, _tt, ct, _callers) in st.stats.items():  # type: ignore[attr-defined]
        key = f"{Path(file).name}:{func}"
        cum[key] = max(cum.get(key, 0.0), ct)
    print(f"{args.steps} PPO steps in {wall:.1f} s ({args.steps / wall:.0f} steps/s, profiled)")
    print("| part | seconds | share |\n|---|---|---|")
    for label, key in PARTS:
        t = sum(v for k, v in cum.items() if k in key.split("|"))
        print(f"| {label} | {t:.1f} | {100 * t / wall:.0f}% |")
    if args.top:
        st.sort_stats("tottime").print_stats(args.top)


if __name__ == "__main__":
    main()
