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


class FusedCNNs(nn.Module):
    """M CNNs of one architecture (:class:`DrexRewardCNN` or :class:`NatureCNN`) on the same input as one
    network, for inference: the first convolutions side by side (M times the output channels), the later
    ones grouped (``groups=M``: each member sees only its own channels), the heads one batched matmul per
    layer. One call instead of M: on 8 stacks of one vectorised step, 3 reward members cost less than half
    the time of three calls (2.5-2.7 against 5.5-6.1 ms, ``benchmarks/atari_ppo.py``), the same numbers to
    float32 rounding.
    ``forward(x)`` on [N, C, 84, 84] (scaled as the members expect) returns [M, N, n_out]; the members'
    weights are copied, so later changes to them are not seen."""

    def __init__(self, members: Sequence[nn.Module]) -> None:
        super().__init__()
        self.ensemble = m = len(members)
        if m == 0 or len({type(x) for x in members}) != 1 or not hasattr(members[0], "features"):
            raise ValueError("FusedCNNs takes one or more CNNs of the same class (features + head)")
        features = [list(x.features) for x in members]  # type: ignore[union-attr, arg-type]
        heads = [list(x.head) for x in members]  # type: ignore[union-attr, arg-type]
        layers: list[nn.Module] = []
        first = True
        with torch.no_grad():
            for i, layer in enumerate(features[0]):
                if isinstance(layer, nn.Conv2d):
                    convs = [f[i] for f in features]
                    fused = nn.Conv2d(layer.in_channels * (1 if first else m), layer.out_channels * m,
                                      layer.kernel_size, layer.stride, layer.padding,  # type: ignore[arg-type]
                                      groups=1 if first else m)
                    fused.weight.copy_(torch.cat([c.weight for c in convs]))
                    assert fused.bias is not None
                    fused.bias.copy_(torch.cat([c.bias for c in convs if c.bias is not None]))
                    layers.append(fused)
                    first = False
                elif not isinstance(layer, nn.Flatten):
                    layers.append(layer)  # activations carry no weights: the members' are the same
            self.convs = nn.Sequential(*layers)
            linears = [[x for x in h if isinstance(x, nn.Linear)] for h in heads]
            self.weights = nn.ParameterList(
                [nn.Parameter(torch.stack([ls[i].weight.T for ls in linears]).clone(), requires_grad=False)
                 for i in range(len(linears[0]))])  # [M, in, out]
            self.biases = nn.ParameterList(
                [nn.Parameter(torch.stack([ls[i].bias for ls in linears])[:, None, :].clone(), requires_grad=False)
                 for i in range(len(linears[0]))])  # [M, 1, out]
        self.head_act = next(x for x in heads[0] if not isinstance(x, nn.Linear))
        self.to(memory_format=torch.channels_last)  # type: ignore[call-overload]  # faster here when fused

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.convs(x.contiguous(memory_format=torch.channels_last))
        # [N, M * C', H', W'] -> [M, N, C' * H' * W'], each member's features flattened as nn.Flatten does
        h = h.contiguous().reshape(len(x), self.ensemble, -1).transpose(0, 1)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = torch.baddbmm(b, h, w)
            if i < last:
                h = self.head_act(h)
        return h
