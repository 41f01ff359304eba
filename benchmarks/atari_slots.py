"""Atari noise rollouts against the number of game slots (``collect``'s ``batch``), alternately in one process.

The pipeline plays one slot per episode (up to 100); fewer slots than episodes mean fewer seeded starts (each
reloads the ROM: about 95 ms) and a shorter tail of finished slots stepped until the last game ends, but smaller
batches for BC's forward pass and episodes queued in waves. For each round: the raw vector environment
(``atari_rollouts.raw_rate``), then the rollouts at each slot count; prints each ratio (rollouts / raw).

    python benchmarks/atari_slots.py --episodes-per-level 4 --steps 1000 --slots 8,12,16,20      # the benchmark's shape
    python benchmarks/atari_slots.py --episodes-per-level 10 --steps 2500 --slots 50,25,17       # the quick preset's
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import torch

from lerp.data.rollouts import noise_rollouts
from lerp.nets import resolve_precision

sys.path.insert(0, str(Path(__file__).parent))
from atari_rollouts import raw_rate, untrained_bc  # noqa: E402

LEVELS = [0.05, 0.25, 0.5, 0.75, 0.95]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--game", default="Pong")
    parser.add_argument("--episodes-per-level", type=int, default=4)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--slots", default="8,12,16,20")
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(1)
    task = f"ALE/{args.game}-v5"
    policy = untrained_bc(task).in_precision(resolve_precision("auto"))
    slots = [int(s) for s in args.slots.split(",")]
    for b in slots:  # build each vector environment outside the timed calls
        noise_rollouts(task, policy, LEVELS[:1], 1, seed=0, max_steps=10, batch=b)
    for r in range(args.rounds):
        raw = raw_rate(args.game, 8, 2000)
        for b in slots:
            start = time.perf_counter()
            trajs = noise_rollouts(task, policy, LEVELS, args.episodes_per_level, seed=0, max_steps=args.steps,
                                   batch=b)
            rate = sum(len(t) for t in trajs) / (time.perf_counter() - start)
            print(f"round {r}, {b} slots: {rate:.0f} agent steps/s, raw {raw:.0f}, ratio {rate / raw:.3f}", flush=True)


if __name__ == "__main__":
    main()
