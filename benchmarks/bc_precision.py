"""BC's Nature CNN forward on 50 Atari stacks, one thread: float32, bfloat16 autocast, and bfloat16 weights
(what ``BCPolicy.in_precision`` runs); median ms per call, then each variant's largest logit difference from
float32 (results/benchmarks.md).

    python benchmarks/bc_precision.py
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import torch

from lerp.nets.cnn import NatureCNN


def main() -> None:
    torch.set_num_threads(1)
    net = NatureCNN(4, 14).eval()
    fast = NatureCNN(4, 14).eval()
    fast.load_state_dict(net.state_dict())
    fast = fast.to(torch.bfloat16)
    x8 = torch.randint(0, 255, (50, 4, 84, 84), dtype=torch.uint8)

    def f32() -> torch.Tensor:
        with torch.no_grad():
            return net(x8.float() / 255)

    def autocast_bf16() -> torch.Tensor:
        with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):
            return net(x8.float() / 255)

    def bf16_weights() -> torch.Tensor:
        with torch.inference_mode():
            return fast((x8.float() / 255).to(torch.bfloat16))

    variants: list[Callable[[], torch.Tensor]] = [f32, autocast_bf16, bf16_weights]
    for f in variants:
        for _ in range(3):
            f()
    times: dict[str, list[float]] = {f.__name__: [] for f in variants}
    for _ in range(5):  # interleaved, so that load changes hit every variant alike
        for f in variants:
            start = time.perf_counter()
            for _ in range(10):
                f()
            times[f.__name__].append((time.perf_counter() - start) / 10 * 1000)
    ref = f32().float()
    for f in variants:
        diff = float((f().float() - ref).abs().max())
        print(f"{f.__name__}: {np.median(times[f.__name__]):.1f} ms, max |logit - float32's| {diff:.2g}")


if __name__ == "__main__":
    main()
