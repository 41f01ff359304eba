"""Convolutional networks for stacks of 84x84 frames (the Atari family), inputs scaled to [0, 1].

``nature``: the Nature-DQN CNN (Mnih et al. 2015), BC's classifier in the D-REX Atari reference and SB3's
``NatureCNN``; ``drex``: the D-REX reference's reward network (4 convolutions with leaky ReLU, then
784 -> 64 -> 1). Both take [N, C, 84, 84] float tensors and return [N, n_out]. When training (autograd on)
they convolve in the channels-last memory layout (the same numbers to float32 rounding), 1.2-1.6x faster
than the default layout on this machine's CPU; for inference the default layout is as fast or faster.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from torch import nn


def kept_rows(shape: tuple[int, ...], rows: Sequence[Sequence[int]]) -> torch.Tensor:
    """A [H, W] multiplier that zeroes the [start, stop) ``rows`` of a frame (a game's score and lives) and
    keeps the rest."""
    keep = torch.ones(shape)
    for start, stop in rows:
        keep[start:stop] = 0.0
    return keep


def _layout(x: torch.Tensor) -> torch.Tensor:
    return x.contiguous(memory_format=torch.channels_last) if torch.is_grad_enabled() else x


class NatureCNN(nn.Module):
    """Conv(C->32, 8, s4) - Conv(32->64, 4, s2) - Conv(64->64, 3, s1) - Linear(3136->512) - Linear(512->n_out),
    ReLU between."""

    def __init__(self, channels: int, n_out: int) -> None:
        super().__init__()
        self.features = nn.Sequential(
            nn.Conv2d(channels, 32, 8, stride=4), nn.ReLU(), nn.Conv2d(32, 64, 4, stride=2), nn.ReLU(),
            nn.Conv2d(64, 64, 3, stride=1), nn.ReLU(), nn.Flatten())
        self.head = nn.Sequential(nn.Linear(64 * 7 * 7, 512), nn.ReLU(), nn.Linear(512, n_out))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(_layout(x)))


class DrexRewardCNN(nn.Module):
    """The D-REX Atari reward net: Conv(C->32, 7, s3) - Conv(32->16, 5, s2) - Conv(16->16, 3) - Conv(16->16, 3),
    leaky ReLU after each, then Linear(784->64) - leaky ReLU - Linear(64->n_out)."""

    def __init__(self, channels: int, n_out: int) -> None:
        super().__init__()
        act = nn.LeakyReLU
        self.features = nn.Sequential(
            nn.Conv2d(channels, 32, 7, stride=3), act(), nn.Conv2d(32, 16, 5, stride=2), act(),
            nn.Conv2d(16, 16, 3, stride=1), act(), nn.Conv2d(16, 16, 3, stride=1), act(), nn.Flatten())
        self.head = nn.Sequential(nn.Linear(16 * 7 * 7, 64), act(), nn.Linear(64, n_out))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(_layout(x)))


CNNS: dict[str, Callable[[int, int], nn.Module]] = {"nature": NatureCNN, "drex": DrexRewardCNN}
"""The CNNs :func:`lerp.nets.body_for` can build, by name."""
