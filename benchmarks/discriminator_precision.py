"""GAIL's discriminator update on Atari stacks, one thread: ``discriminator_step`` on 1024 policy and 1024
demonstration stacks (the Atari presets' batch) with the network in float32 against bfloat16 autocast
(``gail.precision``; the Atari presets' ``auto`` where the CPU does bfloat16 natively). Median seconds per step over
interleaved rounds, each on the same batch from the same weights and Adam state, the two losses beside them; then
``ratio: X`` = float32 s / bfloat16 s (results/benchmarks.md).

    python benchmarks/discriminator_precision.py [--stacks 1024] [--rounds 5]
"""

from __future__ import annotations

import argparse
import copy
import time

import numpy as np
import torch
from gymnasium import spaces

from lerp.algorithms.adversarial import GAILDiscriminator, discriminator_step, make_discriminator
from lerp.data.transitions import Transitions


def batch(rng: np.random.Generator, n: int, actions: int) -> Transitions:
    """``n`` transitions of random 4 x 84 x 84 stacks and one-hot actions."""
    def stacks() -> np.ndarray:
        return rng.integers(0, 256, (n, 4, 84, 84), dtype=np.uint8)
    return Transitions(stacks(), np.eye(actions, dtype=np.float32)[rng.integers(actions, size=n)], stacks(),
                       np.zeros(n, bool))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--stacks", type=int, default=1024, help="stacks of each side a step (the Atari presets: 1024)")
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    space, acts = spaces.Box(0, 255, (4, 84, 84), np.uint8), spaces.Discrete(6)
    disc = make_discriminator(GAILDiscriminator, [], space, acts, (256, 256), use_actions=False, gamma=0.99,
                              frame_mask=[(0, 10)])
    start = torch.optim.Adam(disc.parameters(), lr=1e-3)
    gen, demos = batch(rng, args.stacks, 6), batch(rng, args.stacks, 6)
    discriminator_step(disc, start, gen, demos)  # Adam's moments made once, then every step starts from them
    times: dict[str, list[float]] = {"float32": [], "bfloat16": []}
    losses: dict[str, float] = {}
    for _ in range(args.rounds):  # interleaved, so that load changes hit both alike
        for precision in times:
            net = copy.deepcopy(disc)
            opt = torch.optim.Adam(net.parameters(), lr=1e-3)
            opt.load_state_dict(start.state_dict())
            began = time.perf_counter()
            losses[precision] = discriminator_step(net, opt, gen, demos, precision=precision)[0]
            times[precision].append(time.perf_counter() - began)
    s = {k: float(np.median(v)) for k, v in times.items()}
    print(f"{args.stacks} + {args.stacks} stacks a step: " + ", ".join(
        f"{k} {s[k]:.3f} s (rounds {min(v):.3f}-{max(v):.3f}, loss {losses[k]:.4f})" for k, v in times.items()))
    print(f"ratio: {s['float32'] / s['bfloat16']:.2f}")


if __name__ == "__main__":
    main()
