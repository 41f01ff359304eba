"""The fragmenter: ranked snippet pairs with their noise labels, and the "similar" split of Figure 2.

Pairs are stored as indices into a list of trajectories (which trajectory, where each snippet starts,
how long it is) plus the two noise levels, so every preference objective trains on the same pairs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lerp.data.trajectories import Trajectory
from lerp.errors import LerpError

DEFAULT_ETA_FLOOR = 0.01


@dataclass(frozen=True)
class PairSet:
    """Ranked snippet pairs over a list of trajectories, one row per pair.

    ``better``/``worse`` index the trajectories, ``start_*`` the first action of each snippet,
    ``length_*`` its length (equal on both sides, except where a snippet runs into the end of an
    episode the task terminated, see ``absorbing`` in :func:`make_pairs`), ``eta_*`` the noise labels and
    ``member`` the ensemble member a training pair belongs to (-1 for validation/test pairs) and
    ``stride`` the step between a snippet's states (1: consecutive; the D-REX Atari reference takes every
    4th): the snippet of a side is the states ``start + stride * arange(length)`` (:meth:`steps`).
    """

    better: np.ndarray
    worse: np.ndarray
    start_better: np.ndarray
    start_worse: np.ndarray
    length_better: np.ndarray
    length_worse: np.ndarray
    eta_better: np.ndarray
    eta_worse: np.ndarray
    member: np.ndarray
    stride: np.ndarray

    def __len__(self) -> int:
        return len(self.better)

    @classmethod
    def concat(cls, parts: Sequence[PairSet]) -> PairSet:
        return cls(**{k: np.concatenate([getattr(p, k) for p in parts]) for k in cls.__dataclass_fields__})

    def select(self, mask: np.ndarray) -> PairSet:
        return PairSet(**{k: getattr(self, k)[mask] for k in self.__dataclass_fields__})

    def arrays(self, prefix: str) -> dict[str, np.ndarray]:
        return {f"{prefix}{k}": getattr(self, k) for k in self.__dataclass_fields__}

    @classmethod
    def from_arrays(cls, data: dict[str, np.ndarray], prefix: str) -> PairSet:
        data = dict(data)
        if f"{prefix}length" in data:  # files written before per-side lengths
            data.setdefault(f"{prefix}length_better", data[f"{prefix}length"])
            data.setdefault(f"{prefix}length_worse", data[f"{prefix}length"])
        if f"{prefix}stride" not in data and f"{prefix}better" in data:  # files written before strides
            data[f"{prefix}stride"] = np.ones(len(data[f"{prefix}better"]), dtype=np.int64)
        missing = [k for k in cls.__dataclass_fields__ if f"{prefix}{k}" not in data]
        if missing:
            raise LerpError(f"pair file lacks {', '.join(prefix + k for k in missing)}")
        return cls(**{k: data[f"{prefix}{k}"] for k in cls.__dataclass_fields__})

    def steps(self, side: str, rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The snippets of ``side`` ("better" or "worse") of pairs ``rows`` (all by default): the trajectory
        of each pair [B], its step indices [B, L] (L the longest snippet; padded rows repeat the start) and
        the mask [B, L] of the steps that belong to the snippet."""
        rows = np.arange(len(self)) if rows is None else rows
        start, length = getattr(self, f"start_{side}")[rows], getattr(self, f"length_{side}")[rows]
        k = np.arange(int(length.max()) if len(rows) else 0)
        mask = k[None, :] < length[:, None]
        idx = start[:, None] + np.where(mask, self.stride[rows][:, None] * k[None, :], 0)
        return getattr(self, side)[rows], idx, mask

    def flat_steps(self, offsets: np.ndarray, rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Both snippets of pairs ``rows`` as positions in the trajectories' steps laid end to end
        (``offsets[e]``: trajectory e's first step): indices [B, 2, L] (better 0, worse 1, padded to one width
        L) and their mask [B, 2, L]. What the reward trainer, LESS and the metrics gather snippets with."""
        sides = [self.steps(side, rows) for side in ("better", "worse")]
        width = max(idx.shape[1] for _, idx, _ in sides)
        flat = [np.pad(offsets[traj][:, None] + idx, ((0, 0), (0, width - idx.shape[1]))) for traj, idx, _ in sides]
        masks = [np.pad(mask, ((0, 0), (0, width - mask.shape[1]))) for _, _, mask in sides]
        return np.stack(flat, axis=1), np.stack(masks, axis=1)


def first_steps(lengths: Sequence[int] | np.ndarray) -> np.ndarray:
    """Where each trajectory's steps begin when all are laid end to end (the ``offsets`` of
    :meth:`PairSet.flat_steps`)."""
    return np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)


def make_pairs(trajs: Sequence[Trajectory], n_pairs: int, snippet_len: int, rng: np.random.Generator,
               min_eta_gap: float = 0.05, progress_prior: bool = True, member: int = -1,
               absorbing: bool = False, stride: int = 1, snippet_len_max: int = 0) -> PairSet:
    """The fragmenter: ``n_pairs`` random pairs of snippets from trajectories of different noise levels.

    Each pair takes two trajectories whose noise levels differ by at least ``min_eta_gap``; the less
    noisy one is preferred. Snippets have the same length, ``min(snippet_len, T_better, T_worse)``.
    With ``progress_prior`` the better snippet starts no earlier than the worse one (where its
    episode is long enough), as in D-REX: later states of a better policy should be worth more.

    With ``absorbing``, a snippet of an episode that the task *terminated* (a fall, not the time limit)
    may run past its end: it is cut there, as if the agent then sat in an absorbing state of reward 0.
    Equal-length snippets leave the reward's offset unidentified (adding a constant to r changes no
    preference), and that offset decides whether staying alive is worth anything; snippets that run into
    a fall pin it down.

    With ``stride`` > 1 a snippet takes every ``stride``-th state (the D-REX Atari reference: 4), so
    ``snippet_len`` states span ``(snippet_len - 1) * stride + 1`` steps of the episode.

    With ``snippet_len_max`` > ``snippet_len`` each pair first draws its nominal length uniformly from
    ``snippet_len..snippet_len_max`` (the D-REX Atari reference: 50..200, with stride 4); otherwise every pair's
    is ``snippet_len`` and nothing more is drawn.
    """
    if stride < 1:
        raise LerpError(f"snippet stride must be at least 1, not {stride}")
    etas = np.array([t.eta for t in trajs])
    lengths = np.array([len(t) for t in trajs])
    term = np.array([t.terminated for t in trajs]) if absorbing else np.zeros(len(trajs), dtype=bool)
    if np.isnan(etas).any():
        raise LerpError("every rollout needs a noise label to build ranked pairs")
    levels = np.unique(etas)
    if len(levels) < 2:
        raise LerpError("ranked pairs need rollouts from at least two noise levels")
    cols: dict[str, list[float]] = {k: [] for k in PairSet.__dataclass_fields__}
    attempts = 0
    while len(cols["better"]) < n_pairs:
        attempts += 1
        if attempts > 100 * n_pairs + 1000:
            raise LerpError(f"could not draw pairs with |eta_i - eta_j| >= {min_eta_gap} from levels "
                            f"{levels.tolist()}")
        i, j = rng.integers(len(trajs), size=2)
        if abs(etas[i] - etas[j]) < min_eta_gap - 1e-9 or etas[i] == etas[j]:
            continue
        b, w = (i, j) if etas[i] < etas[j] else (j, i)
        nominal = int(rng.integers(snippet_len, snippet_len_max + 1)) if snippet_len_max > snippet_len else snippet_len
        # nominal snippet length: must fit in every episode that cannot be cut at a termination
        length = int(min([nominal, *((lengths[k] - 1) // stride + 1 for k in (b, w) if not term[k])]))
        span = (length - 1) * stride + 1  # steps of the episode a snippet covers
        last_w = lengths[w] - 1 if term[w] else lengths[w] - span
        start_w = int(rng.integers(0, last_w + 1))
        last_b = lengths[b] - 1 if term[b] else lengths[b] - span
        lo = start_w if progress_prior and start_w <= last_b else 0
        start_b = int(rng.integers(lo, last_b + 1))
        for key, value in (("better", b), ("worse", w), ("start_better", start_b), ("start_worse", start_w),
                           ("length_better", min(length, (lengths[b] - start_b - 1) // stride + 1)),
                           ("length_worse", min(length, (lengths[w] - start_w - 1) // stride + 1)),
                           ("eta_better", etas[b]), ("eta_worse", etas[w]), ("member", member),
                           ("stride", stride)):
            cols[key].append(value)
    ints = {"better", "worse", "start_better", "start_worse", "length_better", "length_worse", "member", "stride"}
    return PairSet(**{k: np.asarray(v, dtype=np.int64 if k in ints else np.float64) for k, v in cols.items()})


def similar_mask(eta_better: np.ndarray, eta_worse: np.ndarray, fraction: float = 1 / 6,
                 eta_floor: float = DEFAULT_ETA_FLOOR) -> np.ndarray:
    """The "similar" pairs of Figure 2: the ``fraction`` of pairs with the smallest |log eta_i - log eta_j|.

    Ties at the cut are broken by order (a stable sort), so exactly ``ceil(fraction * n)`` pairs are kept.
    """
    gap = np.abs(np.log(np.maximum(eta_worse, eta_floor)) - np.log(np.maximum(eta_better, eta_floor)))
    k = int(np.ceil(fraction * len(gap)))
    mask = np.zeros(len(gap), dtype=bool)
    mask[np.argsort(gap, kind="stable")[:k]] = True
    return mask
