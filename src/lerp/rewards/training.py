"""Training the reward ensemble on ranked snippet pairs with a preference objective.

Each member trains on its own pairs (``pairs.member == m``) in minibatches of ``batch_size`` pairs, with
early stopping on the preference accuracy of validation pairs (ties broken by the objective's own
validation loss, both computed in float32, as the model is used); the best state seen is restored.
Afterwards each member's output statistics on the training data are stored with the model for the
RL-time normalisers.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from lerp.config import RewardConfig, ignored_obs
from lerp.data.frames import is_stack, unstack
from lerp.data.pairs import PairSet, first_steps
from lerp.data.trajectories import Trajectory
from lerp.envs.base import action_dim, action_features, is_discrete
from lerp.errors import LerpError
from lerp.nets import is_image, resolve_precision
from lerp.progress import progress
from lerp.rewards.model import IMAGE_CHUNK, RewardModel
from lerp.rewards.objectives import get_objective, preference_loss


def reward_inputs(traj: Trajectory, use_actions: bool, act_space: Any = None) -> np.ndarray:
    """Per-transition inputs of the reward net: s_{t+1} (and a_t), shape [T, D(+A)]; image stacks stay
    uint8 [T, C, H, W] (a quarter of the memory; the model scales them)."""
    if traj.obs.ndim == 4:
        if use_actions:
            raise LerpError("a reward on image stacks reads states only (use_actions is not supported)")
        return traj.obs[1:]
    x = traj.obs[1:].reshape(len(traj), -1).astype(np.float32)
    if not use_actions:
        return x
    acts = action_features(act_space, traj.acts) if act_space is not None else traj.acts.reshape(len(traj), -1)
    return np.concatenate([x, acts], axis=1)


class SnippetIndex:
    """All rollouts' reward inputs in one flat tensor, and index arithmetic to gather pair snippets.

    Transitions are numbered episode after episode (``offsets[e]`` is episode e's first); :meth:`rows`
    returns the inputs of any array of such numbers. Frame stacks are held as their frames, once each
    (:mod:`lerp.data.frames`), and stacked as they are gathered: a quarter of the memory."""

    def __init__(self, trajs: Sequence[Trajectory], use_actions: bool, act_space: Any = None) -> None:
        lengths = np.array([len(t) for t in trajs], dtype=np.int64)
        self.offsets = first_steps(lengths)
        self.n = int(lengths.sum())
        frames = [unstack(t.obs) for t in trajs] if trajs and is_stack(trajs[0].obs) else []
        self.frames: torch.Tensor | None = None
        if frames and all(f is not None for f in frames):
            if use_actions:
                raise LerpError("a reward on image stacks reads states only (use_actions is not supported)")
            self.stack = int(trajs[0].obs.shape[1])
            first = first_steps([len(f) for f in frames])  # type: ignore[arg-type]
            # transition t of episode e leads to stack t + 1, whose first frame is frame first[e] + t + 1
            self.frame_start = np.concatenate([first[e] + 1 + np.arange(n) for e, n in enumerate(lengths)])
            self.frames = torch.as_tensor(np.concatenate(frames))  # type: ignore[arg-type]
            self.x = torch.empty(0)
            return
        xs = [reward_inputs(t, use_actions, act_space) for t in trajs]
        x = np.concatenate(xs)
        self.x = torch.as_tensor(x if x.dtype == np.uint8 else x.astype(np.float32, copy=False))

    def rows(self, idx: np.ndarray) -> torch.Tensor:
        """Inputs of the transitions numbered ``idx`` (any shape): [*idx.shape, n_in] or [*idx.shape, K, H, W]."""
        if self.frames is None:
            return self.x[torch.as_tensor(idx)]
        return self.frames[torch.as_tensor(self.frame_start[idx][..., None] + np.arange(self.stack))]

    def outputs(self, model: RewardModel) -> torch.Tensor:
        """Every member's raw output on every transition, [M, n] (image stacks a chunk at a time), on the model's
        device."""
        device = model.in_mean.device
        if self.frames is None:
            return model(self.x.to(device))
        chunk = IMAGE_CHUNK
        return torch.cat([model(self.rows(np.arange(i, min(i + chunk, self.n))).to(device))
                          for i in range(0, self.n, chunk)], dim=1)

    def gather(self, pairs: PairSet, rows: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        """Inputs [B, 2, L, n_in] and mask [B, 2, L] of the better (0) and worse (1) snippets."""
        idx, mask = pairs.flat_steps(self.offsets, rows)
        return self.rows(idx), torch.as_tensor(mask)


IMAGE_PAIRS = 32
"""Pairs of image snippets per forward pass outside training."""


def snippet_returns(model: RewardModel, m: int, index: SnippetIndex, pairs: PairSet,
                    rows: np.ndarray, precision: str = "float32") -> torch.Tensor:
    """Predicted returns [B, 2] of member ``m`` on the snippets of pairs ``rows``.

    ``precision="bfloat16"`` runs the network's matmuls in bfloat16 (torch autocast; weights, inputs'
    standardisation and the sums stay float32), which CPUs with AMX or AVX512-BF16 do about 3 times faster
    (``benchmarks/reward_training.py``). Without autograd, image snippets are gathered ``IMAGE_PAIRS`` pairs
    at a time (a pair of 50-step snippets of 4x84x84 stacks is 11 MB in float32)."""
    if model.is_image and not torch.is_grad_enabled() and len(rows) > IMAGE_PAIRS:
        return torch.cat([snippet_returns(model, m, index, pairs, rows[i:i + IMAGE_PAIRS], precision)
                          for i in range(0, len(rows), IMAGE_PAIRS)])
    device = model.in_mean.device  # the inputs stay on the CPU and go over a batch of pairs at a time
    x, mask = (t.to(device, non_blocking=True) for t in index.gather(pairs, rows))
    with torch.autocast(device.type, dtype=torch.bfloat16, enabled=precision == "bfloat16"):
        r = model.member_forward(x, m)
    return (r.float() * mask).sum(-1)


def pair_accuracy(model: RewardModel, index: SnippetIndex, pairs: PairSet, member: int | None = None,
                  batch: int = 512) -> np.ndarray:
    """Per pair, whether the model (one member, or the ensemble mean) ranks the better snippet higher."""
    members = range(model.ensemble) if member is None else [member]
    out = []
    with torch.no_grad():
        for i in range(0, len(pairs), batch):
            rows = np.arange(i, min(i + batch, len(pairs)))
            ret = torch.stack([snippet_returns(model, m, index, pairs, rows) for m in members]).mean(0)
            out.append((ret[:, 0] > ret[:, 1]).cpu().numpy())
    return np.concatenate(out) if out else np.zeros(0, dtype=bool)


def output_statistics(model: RewardModel, trajs: Sequence[Trajectory], index: SnippetIndex | None = None,
                      act_space: Any = None) -> None:
    """Store each member's output mean/std on the rollouts' transitions and its mean on the noisiest
    rollouts, for the RL-time normalisers (:mod:`lerp.rewards.normalizers`)."""
    index = index if index is not None else SnippetIndex(trajs, model.use_actions, act_space)
    with torch.no_grad():
        outs = index.outputs(model)
        model.out_mean.copy_(outs.mean(1))
        model.out_std.copy_(outs.std(1) + 1e-8)
        etas = np.array([t.eta for t in trajs])
        noisiest = np.repeat(etas == np.nanmax(etas), [len(t) for t in trajs])
        model.out_floor.copy_(outs[:, torch.as_tensor(noisiest, device=outs.device)].mean(1))


def _loss(ret: torch.Tensor, pairs: PairSet, rows: np.ndarray, cfg: RewardConfig,
          distance: np.ndarray | None) -> torch.Tensor:
    """Mean preference loss of the objective on the returns [B, 2] of pairs ``rows`` (on the returns' device)."""

    def on(values: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(values, device=ret.device).float()

    loss = preference_loss(ret[:, 0], ret[:, 1], on(pairs.eta_better[rows]), on(pairs.eta_worse[rows]), cfg.objective,
                           cfg.eta_floor, None if distance is None else on(distance[rows]))
    assert isinstance(loss, torch.Tensor)
    return loss.mean()


def hold_ignored(model: RewardModel, spec: str) -> None:
    """``reward.ignore_obs`` on a vector-observation model: each named entry's standardised input clamped to
    [0, 0], so that every member reads a constant there (in training, in the saved model and in RL's copy)."""
    if spec:
        ignored = torch.as_tensor(ignored_obs(spec, int(model.obs_dim)))
        model.in_lo[ignored] = 0.0
        model.in_hi[ignored] = 0.0


def train_reward(trajs: Sequence[Trajectory], train: PairSet, val: PairSet, cfg: RewardConfig,
                 obs_space: Any, act_space: Any, seed: int, show_progress: bool = True,
                 frame_mask: Sequence[tuple[int, int]] = (),
                 device: str | torch.device = "cpu") -> tuple[RewardModel, dict[str, Any]]:
    """Train each ensemble member on its pairs (``train.member == m``) with ``cfg.objective``.

    Image observations get the CNN reward (inputs scaled to [0, 1], ``frame_mask`` rows zeroed;
    ``standardize_obs``, ``clip_inputs`` and ``hidden`` do not apply to it). The members train on ``device``
    (:mod:`lerp.devices`; built on the CPU, so from the same weights on any device, the rollouts kept there);
    the model returned is on the CPU."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    objective = get_objective(cfg.objective)
    precision = resolve_precision(cfg.precision, device)
    distances: dict[str, np.ndarray | None] = {"train": None, "val": None}
    if objective.pair_distances is not None:
        distances.update(objective.pair_distances(trajs, {"train": train, "val": val}, act_space))
    index = SnippetIndex(trajs, cfg.use_actions, act_space)
    image = is_image(obs_space)
    if cfg.standardize_obs and not image:
        in_mean, in_std = index.x.mean(0).numpy(), index.x.std(0).numpy() + 1e-6
    else:
        in_mean, in_std = None, None
    obs_dim: int | tuple[int, ...] = tuple(obs_space.shape) if image else int(np.prod(obs_space.shape))
    model = RewardModel(obs_dim, action_dim(act_space), cfg.hidden, cfg.ensemble, cfg.use_actions, in_mean, in_std,
                        discrete_actions=is_discrete(act_space), frame_mask=frame_mask, linear_term=cfg.linear_term)
    if cfg.clip_inputs and not image:
        z = (index.x - model.in_mean) / model.in_std
        model.in_lo.copy_(z.min(0).values)
        model.in_hi.copy_(z.max(0).values)
    if not image:
        hold_ignored(model, cfg.ignore_obs)
    model.to(device)
    history: list[dict[str, Any]] = []
    summary: list[dict[str, Any]] = []
    total = cfg.ensemble * cfg.max_updates
    bar = progress(total, "reward", "update", disable=not show_progress)
    vrows = np.arange(len(val))
    for m in range(cfg.ensemble):
        rows_m = np.flatnonzero(train.member == m)
        if len(rows_m) == 0:
            raise LerpError(f"no training pairs for ensemble member {m}")
        params = list(model.members[m].parameters())
        opt = torch.optim.Adam(params, lr=cfg.learning_rate, weight_decay=cfg.weight_decay)
        best_key: tuple[float, float] = (-1.0, 0.0)
        best_state = {k: v.clone() for k, v in model.members[m].state_dict().items()}
        bad, best_update, update = 0, 0, 0
        for update in range(1, cfg.max_updates + 1):
            rows = rows_m[rng.integers(len(rows_m), size=min(cfg.batch_size, len(rows_m)))]
            loss = _loss(snippet_returns(model, m, index, train, rows, precision), train, rows, cfg,
                         distances["train"])
            opt.zero_grad()
            loss.backward()
            opt.step()
            bar.update(1)
            if update % cfg.eval_every == 0 or update == cfg.max_updates:
                with torch.no_grad():
                    vret = snippet_returns(model, m, index, val, vrows)
                    acc = float((vret[:, 0] > vret[:, 1]).float().mean())
                    vloss = float(_loss(vret, val, vrows, cfg, distances["val"]))
                history.append({"member": m, "update": update, "train_loss": float(loss.detach()), "val_acc": acc,
                                "val_loss": vloss})
                bar.set_postfix(member=m, loss=f"{float(loss.detach()):.3f}", val_acc=f"{acc:.3f}")
                if (acc, -vloss) > best_key:
                    best_key, bad, best_update = (acc, -vloss), 0, update
                    best_state = {k: v.clone() for k, v in model.members[m].state_dict().items()}
                else:
                    bad += 1
                    if bad >= cfg.patience:
                        bar.update(cfg.max_updates - update)
                        break
        model.members[m].load_state_dict(best_state)
        summary.append({"member": m, "best_val_acc": best_key[0], "best_update": best_update,
                        "updates": update, "pairs": int(len(rows_m))})
    bar.close()
    output_statistics(model, trajs, index)
    model.cpu()  # saved, and read by RL and the metrics, on the CPU
    model.meta = {"objective": cfg.objective, "eta_floor": cfg.eta_floor, "precision": precision}
    return model.eval(), {"members": summary, "history": history, "precision": precision}
