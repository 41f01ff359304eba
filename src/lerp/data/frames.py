"""Stacks of frames stored once: K-frame observations kept as their frames, rebuilt as zero-copy views.

A stack observation o_t = (f_{t-K+1}, ..., f_t) shares K-1 frames with o_{t-1}. An episode of T+1 stacks
is stored as its T+K frames (the first stack's K, then each step's newest), a quarter of the bytes for
Atari's 4 x 84 x 84 stacks: that is what makes 20 full-game demonstrations or a hundred noise rollouts fit
in memory and on disk. :func:`stack` rebuilds the stacks as a strided view of the frames (no copy);
:func:`unstack` recovers the frames, and refuses (returns None) when the observations are not such a
sliding window, so no data is ever changed by storing it this way.
"""

from __future__ import annotations

import numpy as np


def is_stack(obs: np.ndarray) -> bool:
    """Image stacks [N, K, H, W] of uint8 frames: the layout this module handles."""
    return obs.ndim == 4 and obs.dtype == np.uint8


def stack(frames: np.ndarray, k: int) -> np.ndarray:
    """The stacks [N - k + 1, k, H, W] of frames [N, H, W], as a read-only view: stack i is frames i..i+k-1."""
    if frames.ndim != 3 or len(frames) < k:
        raise ValueError(f"need frames [N >= {k}, H, W], got {frames.shape}")
    view = np.lib.stride_tricks.sliding_window_view(frames, k, axis=0)  # [N - k + 1, H, W, k]
    return np.moveaxis(view, -1, 1)


def unstack(obs: np.ndarray) -> np.ndarray | None:
    """The frames [N + K - 1, H, W] of stacks obs [N, K, H, W] if each stack is the previous one shifted by
    one frame, else None."""
    if not is_stack(obs):
        return None
    if len(obs) > 1 and not np.array_equal(obs[1:, :-1], obs[:-1, 1:]):
        return None
    return np.concatenate([obs[0], obs[1:, -1]])


class ObsBuffer:
    """The observations of one episode as they arrive: frame stacks are kept as frames (each step adds one),
    anything else (vectors, or stacks that do not slide by one frame) as whole arrays."""

    def __init__(self, first: np.ndarray, sliding: bool = False) -> None:
        """``sliding``: the caller guarantees that every stack appended is the previous one shifted by one
        frame (a vector environment that builds its stacks so), and the check of each step is skipped."""
        self.last, self._sliding = first, sliding
        self._frames: list[np.ndarray] | None = list(first) if is_stack(first[None]) else None
        self._whole: list[np.ndarray] = [] if self._frames is not None else [first]

    def append(self, obs: np.ndarray) -> None:
        if self._frames is not None and not self._sliding and not np.array_equal(obs[:-1], self.last[1:]):
            self._whole = list(self.array())  # not a sliding window after all: keep whole stacks from now on
            self._frames = None
        if self._frames is not None:
            self._frames.append(obs[-1].copy())  # a copy: a view would keep the caller's whole batch alive
        else:
            self._whole.append(obs)
        self.last = obs

    def array(self) -> np.ndarray:
        """All observations so far, [T + 1, ...] (stacks as a view of the frames)."""
        if self._frames is not None:
            return stack(np.asarray(self._frames), len(self.last))
        return np.asarray(self._whole)
