"""The image reward's forward on a discriminator step's batch of Atari stacks, one thread: the frames scaled once
in place for every member (``RewardModel.forward``, what GAIL's discriminator, AIRL and the learned reward's
training run) against the arithmetic written out, ``(x.float() - mean) / std * keep``, for each member. Median ms
per call over interleaved rounds for one member (GAIL's discriminator) and three (LERP's ensemble), the scaling
alone too, then ``ratio: X`` = written-out ms / in-place ms for the three members; the outputs are checked equal
bit for bit (results/benchmarks.md).

    python benchmarks/reward_frames.py [--stacks 1024] [--rounds 5]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np
import torch

from lerp.rewards.model import IMAGE_CHUNK, RewardModel


def written_out(model: RewardModel, x: torch.Tensor) -> torch.Tensor:
    """Every member on its own out-of-place scaling of the stacks, in the model's chunks."""
    chunks = []
    for i in range(0, len(x), IMAGE_CHUNK):
        c = x[i:i + IMAGE_CHUNK]
        chunks.append(torch.stack([member((c.float() - model.in_mean) / model.in_std * model.pixel_keep).reshape(-1)
                                   for member in model.members]))
    return torch.cat(chunks, dim=1)


def measure(model: RewardModel, x: torch.Tensor, rounds: int) -> dict[str, float]:
    """Median ms per call of the scaling and of the forward pass, written out and in place."""
    variants: dict[str, Callable[[], object]] = {
        "scaling, written out": lambda: (x.float() - model.in_mean) / model.in_std * model.pixel_keep,
        "scaling, in place": lambda: model.scaled_images(x),
        "forward, written out": lambda: written_out(model, x),
        "forward, in place": lambda: model(x)}
    times: dict[str, list[float]] = {name: [] for name in variants}
    with torch.no_grad():
        assert torch.equal(model(x), written_out(model, x)), "the two paths give other numbers"
        for _ in range(rounds):  # interleaved, so that load changes hit every variant alike
            for name, f in variants.items():
                start = time.perf_counter()
                f()
                times[name].append((time.perf_counter() - start) * 1000)
    return {name: float(np.median(t)) for name, t in times.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--stacks", type=int, default=1024, help="stacks a call (GAIL: 1024 of each side a step)")
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    x = torch.randint(0, 256, (args.stacks, 4, 84, 84), dtype=torch.uint8)
    ms: dict[str, float] = {}
    for members in (1, 3):
        model = RewardModel((4, 84, 84), 6, ensemble=members, frame_mask=[(0, 10)]).eval()
        ms = measure(model, x, args.rounds)
        print(f"{members} member(s), {args.stacks} stacks: " + ", ".join(f"{k} {v:.0f} ms" for k, v in ms.items()))
    print(f"ratio: {ms['forward, written out'] / ms['forward, in place']:.2f}")


if __name__ == "__main__":
    main()
