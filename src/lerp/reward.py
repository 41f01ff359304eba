"""The learned reward: an ensemble of MLPs trained on ranked snippet pairs.

The reward of a transition (s_t, a_t, s_{t+1}) is r_theta(s_{t+1}) (or r_theta(s_{t+1}, a_t) with
``use_actions``), the state the action led to, as in D-REX. Inputs are standardised with the mean and
std of the training rollouts (stored with the model). Each member trains on its own pairs in
minibatches, with early stopping on the preference accuracy of validation pairs. The ensemble's
prediction is the mean of all members (the D-REX code, by a known bug, used only the last one).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from lerp.config import RewardConfig
from lerp.errors import LerpError
from lerp.nets import load_module, mlp, save_module
from lerp.preferences import PairSet, preference_loss
from lerp.progress import progress
from lerp.trajectories import Trajectory


def reward_inputs(traj: Trajectory, use_actions: bool) -> np.ndarray:
    """Per-transition inputs of the reward net: s_{t+1} (and a_t), shape [T, D(+A)]."""
    x = traj.obs[1:]
    return np.concatenate([x, traj.acts], axis=1) if use_actions else x


class RewardModel(nn.Module):
    """An ensemble of reward MLPs with input standardisation.

    ``predict(obs, acts)`` returns the ensemble-mean per-step reward, shape [T], for ``obs`` of shape
    [T, obs_dim] (the states reached, s_{t+1}); it is the raw output, before any RL-time normalisation.
    """

    in_mean: torch.Tensor
    in_std: torch.Tensor
    in_lo: torch.Tensor
    in_hi: torch.Tensor
    out_mean: torch.Tensor
    out_std: torch.Tensor
    out_floor: torch.Tensor

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int] = (256, 256), ensemble: int = 3,
                 use_actions: bool = False, in_mean: np.ndarray | None = None,
                 in_std: np.ndarray | None = None) -> None:
        super().__init__()
        self.obs_dim, self.act_dim, self.hidden = obs_dim, act_dim, tuple(hidden)
        self.use_actions = use_actions
        n_in = obs_dim + (act_dim if use_actions else 0)
        self.members = nn.ModuleList([mlp(n_in, hidden, 1) for _ in range(ensemble)])
        self.register_buffer("in_mean", torch.as_tensor(in_mean if in_mean is not None else np.zeros(n_in),
                                                        dtype=torch.float32))
        self.register_buffer("in_std", torch.as_tensor(in_std if in_std is not None else np.ones(n_in),
                                                       dtype=torch.float32))
        # Range of the standardised training inputs; with clip_inputs, inputs are clamped to it so that
        # states unlike any in the training data cannot earn rewards by extrapolation.
        self.register_buffer("in_lo", torch.full((n_in,), -torch.inf))
        self.register_buffer("in_hi", torch.full((n_in,), torch.inf))
        # Mean/std of each member's output on the training states ("fixed" normalisation in RL).
        self.register_buffer("out_mean", torch.zeros(ensemble))
        self.register_buffer("out_std", torch.ones(ensemble))
        # Each member's mean output on the noisiest rollouts ("floor" normalisation in RL: near-random
        # behaviour earns about 0, so neither dying nor flailing pays).
        self.register_buffer("out_floor", torch.zeros(ensemble))
        self.meta: dict[str, Any] = {}

    @property
    def ensemble(self) -> int:
        return len(self.members)

    def member_forward(self, x: torch.Tensor, m: int) -> torch.Tensor:
        """Raw output of member ``m`` on (unstandardised) inputs [..., n_in] -> [...]."""
        member: nn.Module = self.members[m]
        z = (x - self.in_mean) / self.in_std
        return member(torch.maximum(torch.minimum(z, self.in_hi), self.in_lo)).squeeze(-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """All members on inputs [N, n_in] -> [M, N]."""
        return torch.stack([self.member_forward(x, m) for m in range(self.ensemble)])

    def _inputs(self, obs: np.ndarray, acts: np.ndarray | None) -> torch.Tensor:
        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim != 2 or obs.shape[1] != self.obs_dim:
            raise LerpError(f"obs must have shape [T, {self.obs_dim}], got {list(obs.shape)}")
        if self.use_actions:
            if acts is None:
                raise LerpError("this reward model reads (state, action): pass acts")
            acts = np.asarray(acts, dtype=np.float32)
            if acts.shape != (len(obs), self.act_dim):
                raise LerpError(f"acts must have shape [{len(obs)}, {self.act_dim}], got {list(acts.shape)}")
            obs = np.concatenate([obs, acts], axis=1)
        return torch.as_tensor(obs)

    def predict_members(self, obs: np.ndarray, acts: np.ndarray | None = None) -> np.ndarray:
        """Per-member rewards, shape [M, T]."""
        with torch.no_grad():
            return self(self._inputs(obs, acts)).numpy()

    def predict(self, obs: np.ndarray, acts: np.ndarray | None = None) -> np.ndarray:
        """Ensemble-mean reward per step, shape [T]."""
        return self.predict_members(obs, acts).mean(0)

    def predict_return(self, traj: Trajectory) -> float:
        """Predicted return of a trajectory: sum over t of r(s_{t+1}, a_t)."""
        return float(self.predict(traj.obs[1:], traj.acts if self.use_actions else None).sum())

    def save(self, folder: Path) -> None:
        meta = {"kind": "reward", "obs_dim": self.obs_dim, "act_dim": self.act_dim, "hidden": list(self.hidden),
                "ensemble": self.ensemble, "use_actions": self.use_actions, **self.meta}
        save_module(Path(folder), "model", self.state_dict(), meta)

    @classmethod
    def load(cls, path: str | Path) -> RewardModel:
        """Load a model saved by :meth:`save` (a folder, or the path of its ``model.json``)."""
        folder = Path(path)
        if folder.is_file() or folder.suffix in (".json", ".safetensors"):
            folder = folder.parent
        state, meta = load_module(folder, "model", "reward")
        model = cls(meta["obs_dim"], meta["act_dim"], meta["hidden"], meta["ensemble"], meta["use_actions"])
        try:
            missing, unexpected = model.load_state_dict(state, strict=False)
        except RuntimeError as exc:
            raise LerpError(f"{folder}: the saved tensors do not fit the network in model.json ({exc})") from None
        # models saved before input clipping and the floor statistic lack these (defaults: no clip, 0)
        if unexpected or set(missing) - {"in_lo", "in_hi", "out_floor"}:
            raise LerpError(f"{folder}: model.safetensors does not match model.json (missing {missing}, "
                            f"unexpected {unexpected})")
        model.meta = {k: v for k, v in meta.items()
                      if k not in ("kind", "obs_dim", "act_dim", "hidden", "ensemble", "use_actions")}
        return model.eval()


class FrozenEnsemble:
    """A read-only copy of a :class:`RewardModel` for the RL hot path: the members' weights stacked into
    float32 numpy arrays so that the whole ensemble is one batched matmul per layer. On the few
    observations of one vectorised step, numpy's per-call overhead is a fraction of torch's (about 100 us
    against 150 us for 3 x 2x256 members on 8 observations). ``__call__(x)`` on raw inputs [N, n_in]
    returns per-member rewards [M, N]."""

    def __init__(self, model: RewardModel) -> None:
        linears = [[mod for mod in member.modules() if isinstance(mod, nn.Linear)] for member in model.members]
        depth = len(linears[0])
        with torch.no_grad():
            self.weights = [np.ascontiguousarray(torch.stack([ls[i].weight.T for ls in linears]).numpy())
                            for i in range(depth)]
            self.biases = [torch.stack([ls[i].bias for ls in linears])[:, None, :].numpy().copy()
                           for i in range(depth)]
            self.mean, self.std = model.in_mean.numpy().copy(), model.in_std.numpy().copy()
            self.lo, self.hi = model.in_lo.numpy().copy(), model.in_hi.numpy().copy()
        self.ensemble = model.ensemble

    def __call__(self, x: np.ndarray) -> np.ndarray:
        z = np.clip((np.asarray(x, dtype=np.float32) - self.mean) / self.std, self.lo, self.hi)
        h: np.ndarray = np.broadcast_to(z, (self.ensemble, *z.shape))
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = h @ w + b
            if i < len(self.weights) - 1:
                np.maximum(h, 0.0, out=h)
        return h[..., 0]


class SnippetIndex:
    """All rollouts' reward inputs in one flat tensor, and index arithmetic to gather pair snippets."""

    def __init__(self, trajs: Sequence[Trajectory], use_actions: bool) -> None:
        xs = [reward_inputs(t, use_actions) for t in trajs]
        self.x = torch.as_tensor(np.concatenate(xs), dtype=torch.float32)
        self.offsets = np.concatenate([[0], np.cumsum([len(x) for x in xs])[:-1]]).astype(np.int64)

    def gather(self, pairs: PairSet, rows: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        """Inputs [B, 2, L, n_in] and mask [B, 2, L] of the better (0) and worse (1) snippets."""
        lengths = np.stack([pairs.length_better[rows], pairs.length_worse[rows]], axis=1)  # [B, 2]
        steps = np.arange(lengths.max())
        mask = steps[None, None, :] < lengths[:, :, None]  # [B, 2, L]
        idx = np.stack([self.offsets[pairs.better[rows]] + pairs.start_better[rows],
                        self.offsets[pairs.worse[rows]] + pairs.start_worse[rows]], axis=1)
        idx = idx[:, :, None] + np.where(mask, steps[None, None, :], 0)
        return self.x[torch.as_tensor(idx)], torch.as_tensor(mask)


def snippet_returns(model: RewardModel, m: int, index: SnippetIndex, pairs: PairSet,
                    rows: np.ndarray) -> torch.Tensor:
    """Predicted returns [B, 2] of member ``m`` on the snippets of pairs ``rows``."""
    x, mask = index.gather(pairs, rows)
    r = model.member_forward(x, m)
    return (r * mask).sum(-1)


def pair_accuracy(model: RewardModel, index: SnippetIndex, pairs: PairSet, member: int | None = None,
                  batch: int = 512) -> np.ndarray:
    """Per pair, whether the model (one member, or the ensemble mean) ranks the better snippet higher."""
    members = range(model.ensemble) if member is None else [member]
    out = []
    with torch.no_grad():
        for i in range(0, len(pairs), batch):
            rows = np.arange(i, min(i + batch, len(pairs)))
            ret = torch.stack([snippet_returns(model, m, index, pairs, rows) for m in members]).mean(0)
            out.append((ret[:, 0] > ret[:, 1]).numpy())
    return np.concatenate(out) if out else np.zeros(0, dtype=bool)


def train_reward(trajs: Sequence[Trajectory], train: PairSet, val: PairSet, cfg: RewardConfig,
                 obs_dim: int, act_dim: int, seed: int, show_progress: bool = True
                 ) -> tuple[RewardModel, dict[str, Any]]:
    """Train each ensemble member on its pairs (``train.member == m``) with ``cfg.objective``."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    index = SnippetIndex(trajs, cfg.use_actions)
    if cfg.standardize_obs:
        in_mean, in_std = index.x.mean(0).numpy(), index.x.std(0).numpy() + 1e-6
    else:
        in_mean, in_std = None, None
    model = RewardModel(obs_dim, act_dim, cfg.hidden, cfg.ensemble, cfg.use_actions, in_mean, in_std)
    if cfg.clip_inputs:
        z = (index.x - model.in_mean) / model.in_std
        model.in_lo.copy_(z.min(0).values)
        model.in_hi.copy_(z.max(0).values)
    history: list[dict[str, Any]] = []
    summary: list[dict[str, Any]] = []
    total = cfg.ensemble * cfg.max_updates
    bar = progress(total, "reward", "update", disable=not show_progress)
    for m in range(cfg.ensemble):
        rows_m = np.flatnonzero(train.member == m)
        if len(rows_m) == 0:
            raise LerpError(f"no training pairs for ensemble member {m}")
        params = list(model.members[m].parameters())
        opt = torch.optim.Adam(params, lr=cfg.learning_rate, weight_decay=cfg.weight_decay)
        best_key: tuple[float, float] = (-1.0, 0.0)
        best_state = {k: v.clone() for k, v in model.members[m].state_dict().items()}
        bad, best_update = 0, 0
        for update in range(1, cfg.max_updates + 1):
            rows = rows_m[rng.integers(len(rows_m), size=min(cfg.batch_size, len(rows_m)))]
            ret = snippet_returns(model, m, index, train, rows)
            loss = preference_loss(ret[:, 0], ret[:, 1], torch.as_tensor(train.eta_better[rows]).float(),
                                   torch.as_tensor(train.eta_worse[rows]).float(), cfg.objective,
                                   cfg.eta_floor).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            bar.update(1)
            if update % cfg.eval_every == 0 or update == cfg.max_updates:
                with torch.no_grad():
                    vrows = np.arange(len(val))
                    vret = snippet_returns(model, m, index, val, vrows)
                    acc = float((vret[:, 0] > vret[:, 1]).float().mean())
                    vloss = float(torch.nn.functional.softplus(-(vret[:, 0] - vret[:, 1])).mean())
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
    with torch.no_grad():
        outs = model(index.x)
        model.out_mean.copy_(outs.mean(1))
        model.out_std.copy_(outs.std(1) + 1e-8)
        etas = np.array([t.eta for t in trajs])
        noisiest = np.repeat(etas == np.nanmax(etas), [len(t) for t in trajs])
        model.out_floor.copy_(outs[:, torch.as_tensor(noisiest)].mean(1))
    model.meta = {"objective": cfg.objective, "eta_floor": cfg.eta_floor}
    return model.eval(), {"members": summary, "history": history}
