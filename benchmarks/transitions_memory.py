"""Memory of the demonstrations' transitions: states indexed once (``Transitions.of``) against two arrays of s_t
and s_{t+1}. Builds ``--episodes`` frame-stacked episodes of ``--steps`` steps (4 x 84 x 84 uint8, as a trajectory
file loads them: views of their frames), then each layout, and prints the bytes each holds and the peak of the
allocations made while building it (tracemalloc; numpy reports its arrays to it). Last line: ``ratio: X``
(indexed / two arrays, held bytes).

    python benchmarks/transitions_memory.py                           # 20 episodes of 3000 steps (~1.7 GB vs 3.4 GB)
    python benchmarks/transitions_memory.py --episodes 4 --steps 500  # a quick look
"""

from __future__ import annotations

import argparse
import gc
import tracemalloc
from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces

from lerp.data.frames import stack
from lerp.data.trajectories import Trajectory
from lerp.data.transitions import Transitions, states
from lerp.envs.base import action_features


def episodes(n: int, steps: int, seed: int = 0) -> list[Trajectory]:
    rng = np.random.default_rng(seed)
    return [Trajectory(obs=stack(rng.integers(0, 256, size=(steps + 4, 84, 84), dtype=np.uint8), 4),
                       acts=rng.integers(6, size=steps), rews=np.zeros(steps)) for _ in range(n)]


def two_arrays(trajs: list[Trajectory], act_space: Any) -> Transitions:
    """s_t and s_{t+1} as two arrays (each state of an episode's inside twice)."""
    return Transitions(np.concatenate([states(t.obs[:-1]) for t in trajs]),
                       np.concatenate([action_features(act_space, t.acts) for t in trajs]).astype(np.float32),
                       np.concatenate([states(t.obs[1:]) for t in trajs]),
                       np.zeros(sum(len(t) for t in trajs), dtype=bool))


def measure(build: Callable[[], Any]) -> tuple[int, int]:
    """Bytes held by what ``build`` returns and the peak of the allocations made while building it."""
    gc.collect()
    tracemalloc.start()
    out = build()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    held = int(out.nbytes)
    del out
    gc.collect()
    return held, int(peak)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--steps", type=int, default=3000)
    args = ap.parse_args()
    trajs, act_space = episodes(args.episodes, args.steps), spaces.Discrete(6)
    frames = args.episodes * (args.steps + 4) * 84 * 84
    print(f"{args.episodes} episodes x {args.steps} steps of 4x84x84 uint8 stacks "
          f"(the trajectories' frames: {frames / 1e9:.3f} GB)")
    results = {}
    for name, build in (("two arrays", lambda: two_arrays(trajs, act_space)),
                        ("indexed", lambda: Transitions.of(trajs, act_space))):
        held, peak = measure(build)
        results[name] = held
        print(f"{name:>10}: holds {held:,} bytes ({held / 1e9:.3f} GB), peak while building {peak / 1e9:.3f} GB")
    print(f"ratio: {results['indexed'] / results['two arrays']:.3f}")


if __name__ == "__main__":
    main()
