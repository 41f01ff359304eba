"""Atari noise-rollout throughput, BC's CNN in the loop, against the raw vectorised ALE.

Raw: ale-py's own vector environment (``ale_py.vector_env.AtariVectorEnv``, C++ threads, the same
preprocessing: frame skip 4 with max-pooling, 84x84 grayscale, 4-stack, no sticky actions) stepping
``--envs`` games with random actions, one thread. Rollouts: :func:`lerp.data.rollouts.noise_rollouts` of a BC
policy with the Nature CNN (what the pipeline runs) at the Atari presets' noise levels (4 episodes per level
of at most 1000 steps by default; ``--episodes-per-level 10 --steps 2500`` is the quick preset's shape), BC's
forward in
float32 and in ``--precision`` (``rollouts.precision``: ``auto`` is bfloat16 where the CPU does it natively).
Both are measured ``--repeats`` times in pairs, back to back (this machine's speed drifts by a third over
minutes, so a ratio of measurements taken apart is noise); prints frames/s of each (agent steps x 4, the
medians) and ``ratio: X``, the median of the pairs' ratios (rollouts in ``--precision`` / raw), as its last
line. Goal: ratio >= 0.5.

    python benchmarks/atari_rollouts.py [--game Pong] [--steps 1000] [--episodes-per-level 4] [--precision auto]
                                        [--repeats 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from lerp.config import resolve
from lerp.data.rollouts import noise_rollouts
from lerp.envs import task_spaces
from lerp.envs.atari import rom_id
from lerp.nets import body_for, resolve_precision
from lerp.policies import BCPolicy, bc_outputs


def raw_rate(game: str, envs: int, steps: int) -> float:
    """Agent steps/s of AtariVectorEnv with random actions."""
    from ale_py.vector_env import AtariVectorEnv

    venv = AtariVectorEnv(rom_id(game), num_envs=envs, num_threads=1,
                          repeat_action_probability=0.0, reward_clipping=False, use_fire_reset=False)
    venv.reset(seed=0)
    n = int(venv.single_action_space.n)
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    for _ in range(steps):
        venv.step(rng.integers(n, size=envs))
    rate = envs * steps / (time.perf_counter() - start)
    venv.close()
    return rate


def untrained_bc(task: str) -> BCPolicy:
    """BC's Nature CNN over the game's actions, initialised from torch seed 0 (its speed is what is measured),
    sampling its action from its softmax as the Atari presets' BC does (``bc.sample``)."""
    obs_space, act_space = task_spaces(task)
    torch.manual_seed(0)
    return BCPolicy(body_for(obs_space, 0, (), bc_outputs(act_space)), np.zeros(1, np.float32),
                    np.full(1, 255.0, np.float32), obs_space, act_space, (), sample=resolve(task, "quick").bc.sample)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--game", default="Pong")
    parser.add_argument("--steps", type=int, default=1000,
                        help="most agent steps per rollout episode (the quick preset: 2500)")
    parser.add_argument("--episodes-per-level", type=int, default=4,
                        help="rollouts per noise level (the quick preset: 10)")
    parser.add_argument("--envs", type=int, default=8, help="games of the raw vector environment")
    parser.add_argument("--precision", default="auto", help="BC's forward: float32, bfloat16 or auto")
    parser.add_argument("--repeats", type=int, default=3,
                        help="pairs of measurements (raw, then rollouts); the ratio is the median of theirs")
    args = parser.parse_args()
    torch.set_num_threads(1)
    task = f"ALE/{args.game}-v5"
    policy = untrained_bc(task)
    precision = resolve_precision(args.precision)

    def rollout_rate(prec: str) -> tuple[float, int]:
        start = time.perf_counter()
        trajs = noise_rollouts(task, policy.in_precision(prec), [0.05, 0.25, 0.5, 0.75, 0.95],
                               args.episodes_per_level, seed=0, max_steps=args.steps)
        steps = sum(len(t) for t in trajs)
        return steps / (time.perf_counter() - start), steps

    rate32, steps = rollout_rate("float32")  # also builds the vector environment, outside the timed pairs
    pairs = []
    for _ in range(args.repeats):  # raw then rollouts, back to back: a pair sees the same machine
        raw = raw_rate(args.game, args.envs, 2000)
        rate = rollout_rate(precision)[0]
        pairs.append((raw, rate))
        print(f"pair: raw {raw:.0f}, rollouts {rate:.0f} agent steps/s, ratio {rate / raw:.3f}")
    raw, rate = (float(np.median([p[i] for p in pairs])) for i in (0, 1))
    ratio = float(np.median([r / w for w, r in pairs]))
    print(f"raw AtariVectorEnv ({args.envs} games, 1 thread): {4 * raw:.0f} frames/s ({raw:.0f} agent steps/s), "
          f"median of {len(pairs)}")
    print(f"noise rollouts, Nature CNN in float32:   {4 * rate32:.0f} frames/s ({rate32:.0f} agent steps/s, "
          f"{steps} steps; ratio {rate32 / raw:.3f})")
    print(f"noise rollouts, Nature CNN in {precision}:  {4 * rate:.0f} frames/s ({rate:.0f} agent steps/s), "
          f"median of {len(pairs)}")
    print(f"ratio: {ratio:.3f}")


if __name__ == "__main__":
    main()
