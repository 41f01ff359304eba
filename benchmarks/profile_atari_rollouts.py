"""Profile of the Atari noise rollouts at the quick shape (50 Pong games of at most 1500 steps, BC in bfloat16),
cProfile sorted by own time: where a rollout step goes (results/benchmarks.md).

    python benchmarks/profile_atari_rollouts.py
"""

from __future__ import annotations

import cProfile
import pstats

import numpy as np
import torch

from lerp.data.rollouts import noise_rollouts
from lerp.envs import task_spaces
from lerp.nets import body_for
from lerp.policies import BCPolicy, bc_outputs


def main() -> None:
    torch.set_num_threads(1)
    task = "ALE/Pong-v5"
    obs_space, act_space = task_spaces(task)
    torch.manual_seed(0)
    policy = BCPolicy(body_for(obs_space, 0, (), bc_outputs(act_space)), np.zeros(1, np.float32),
                      np.full(1, 255.0, np.float32), obs_space, act_space, ()).in_precision("bfloat16")
    noise_rollouts(task, policy, [0.05, 0.5], 2, seed=0, max_steps=50)  # warm-up
    profile = cProfile.Profile()
    profile.enable()
    trajs = noise_rollouts(task, policy, [0.05, 0.25, 0.5, 0.75, 0.95], 10, seed=0, max_steps=1500)
    profile.disable()
    print(sum(len(t) for t in trajs), "steps; episode lengths", [len(t) for t in trajs])
    pstats.Stats(profile).sort_stats("tottime").print_stats(14)


if __name__ == "__main__":
    main()
