"""The learned reward model: an ensemble of networks, and its frozen numpy copy for the RL hot path.

The reward of a transition (s_t, a_t, s_{t+1}) is r_theta(s_{t+1}) (or r_theta(s_{t+1}, a_t) with
``use_actions``; discrete actions one-hot), the state the action led to, as in D-REX. Inputs are
standardised with the mean and std of the training rollouts (stored with the model). Image stacks
(uint8 [C, H, W], Atari) go through the D-REX reference's CNN instead, scaled to [0, 1], with the rows of
``frame_mask`` (the game's score and lives, :data:`lerp.envs.atari.MASKS`) zeroed inside the model, so
``predict`` takes raw frames and the score can never be read off them. The ensemble's
prediction is the mean of all members (the D-REX code, by a known bug, used only the last one).
Training is in :mod:`lerp.rewards.training`; what PPO optimises in :mod:`lerp.rewards.normalizers`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from lerp.data.trajectories import Trajectory
from lerp.errors import LerpError
from lerp.nets import body_for, load_module, mlp, save_module
from lerp.nets.cnn import FusedCNNs, kept_rows

IMAGE_CHUNK = 512
"""Image stacks per CNN forward pass outside training (bounds the memory of long trajectories)."""


class LinearPlusMLP(nn.Module):
    """A member with a linear term: ``mlp(z) + w . z`` on the standardised (clamped) input ``z``. The MLP fits
    the rankings where the data is; the linear term keeps paying along the directions they agree on, up to the
    clamp (``reward.linear_term``, a lever of results/levers.md)."""

    def __init__(self, n_in: int, hidden: Sequence[int]) -> None:
        super().__init__()
        self.mlp = mlp(n_in, hidden, 1)
        self.linear = nn.Linear(n_in, 1, bias=False)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = self.mlp(z) + self.linear(z)
        return out


class RewardModel(nn.Module):
    """An ensemble of reward networks (MLPs on vectors, CNNs on image stacks) with input standardisation.

    ``predict(obs, acts)`` returns the ensemble-mean per-step reward, shape [T], for ``obs`` of shape
    [T, obs_dim] or [T, C, H, W] (the states reached, s_{t+1}); it is the raw output, before any RL-time
    normalisation. ``obs_dim`` is an int for vectors, the shape (C, H, W) for images.
    """

    in_mean: torch.Tensor
    in_std: torch.Tensor
    in_lo: torch.Tensor
    in_hi: torch.Tensor
    out_mean: torch.Tensor
    out_std: torch.Tensor
    out_floor: torch.Tensor
    pixel_keep: torch.Tensor

    def __init__(self, obs_dim: int | Sequence[int], act_dim: int, hidden: Sequence[int] = (256, 256),
                 ensemble: int = 3, use_actions: bool = False, in_mean: np.ndarray | None = None,
                 in_std: np.ndarray | None = None, discrete_actions: bool = False,
                 frame_mask: Sequence[Sequence[int]] = (), linear_term: bool = False) -> None:
        super().__init__()
        self.obs_shape = (int(obs_dim),) if isinstance(obs_dim, int | np.integer) else tuple(int(d) for d in obs_dim)
        self.obs_dim = int(np.prod(self.obs_shape))
        self.act_dim, self.hidden = act_dim, tuple(hidden)
        self.use_actions, self.discrete_actions = use_actions, discrete_actions
        self.is_image = len(self.obs_shape) == 3
        self.frame_mask = tuple((int(a), int(b)) for a, b in frame_mask)
        self.linear_term = bool(linear_term)
        if self.is_image:
            if use_actions:
                raise LerpError("a reward on image stacks reads states only (use_actions is not supported)")
            if linear_term:
                raise LerpError("a reward on image stacks is the reference's CNN (linear_term is for vectors)")
            space = gym.spaces.Box(0, 255, self.obs_shape, np.uint8)
            self.members = nn.ModuleList([body_for(space, 0, hidden, 1, cnn="drex") for _ in range(ensemble)])
            n_in = 1  # one scale for every pixel: [0, 255] -> [0, 1]
            in_mean, in_std = np.zeros(1), np.full(1, 255.0)
            self.register_buffer("pixel_keep", kept_rows(self.obs_shape[1:], self.frame_mask))
        else:
            n_in = self.obs_dim + (act_dim if use_actions else 0)
            self.members = nn.ModuleList([LinearPlusMLP(n_in, hidden) if linear_term else mlp(n_in, hidden, 1)
                                          for _ in range(ensemble)])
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

    def scaled_images(self, x: torch.Tensor) -> torch.Tensor:
        """Image stacks (any dtype) as every member reads them: scaled to [0, 1], score and lives rows zeroed.
        One float32 copy, scaled in place (the same numbers as ``(x - mean) / std * keep``, without its three
        temporaries: 1024 stacks are 116 MB a copy)."""
        return x.to(torch.float32, copy=True).sub_(self.in_mean).div_(self.in_std).mul_(self.pixel_keep)

    def member_forward(self, x: torch.Tensor, m: int) -> torch.Tensor:
        """Raw output of member ``m`` on (unstandardised) inputs [..., n_in] (images: [..., C, H, W], any
        dtype) -> [...]."""
        if self.is_image:
            return self._on_scaled(self.scaled_images(x), m)
        z = (x - self.in_mean) / self.in_std
        return self.members[m](torch.maximum(torch.minimum(z, self.in_hi), self.in_lo)).squeeze(-1)

    def _on_scaled(self, scaled: torch.Tensor, m: int) -> torch.Tensor:
        """Member ``m`` on image stacks [..., C, H, W] already scaled (:meth:`scaled_images`) -> [...]."""
        member: nn.Module = self.members[m]
        return member(scaled.reshape(-1, *self.obs_shape)).reshape(scaled.shape[:-3])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """All members on inputs [N, n_in] -> [M, N] (image stacks in chunks of ``IMAGE_CHUNK``, scaled once for
        every member)."""
        if not self.is_image:
            return torch.stack([self.member_forward(x, m) for m in range(self.ensemble)])
        if len(x) > IMAGE_CHUNK:
            return torch.cat([self(x[i:i + IMAGE_CHUNK]) for i in range(0, len(x), IMAGE_CHUNK)], dim=1)
        scaled = self.scaled_images(x)
        return torch.stack([self._on_scaled(scaled, m) for m in range(self.ensemble)])

    def _inputs(self, obs: np.ndarray, acts: np.ndarray | None) -> torch.Tensor:
        if self.is_image:
            obs = np.asarray(obs)
            if obs.ndim != 4 or obs.shape[1:] != self.obs_shape:
                raise LerpError(f"obs must have shape [T, {', '.join(map(str, self.obs_shape))}], "
                                f"got {list(obs.shape)}")
            return torch.as_tensor(obs if obs.flags.writeable else obs.copy())  # stacks may be read-only views
        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim != 2 or obs.shape[1] != self.obs_dim:
            raise LerpError(f"obs must have shape [T, {self.obs_dim}], got {list(obs.shape)}")
        if self.use_actions:
            if acts is None:
                raise LerpError("this reward model reads (state, action): pass acts")
            acts = np.asarray(acts)
            if self.discrete_actions and acts.ndim == 1:
                acts = np.eye(self.act_dim, dtype=np.float32)[acts.astype(np.int64)]
            acts = acts.astype(np.float32)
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
        """Predicted raw return of a trajectory: sum over t of r(s_{t+1}, a_t)."""
        return float(self.predict(traj.obs[1:], traj.acts if self.use_actions else None).sum())

    def predict_members_traj(self, traj: Trajectory) -> np.ndarray:
        """Per-member raw rewards [M, T] of a trajectory's transitions."""
        return self.predict_members(traj.obs[1:], traj.acts if self.use_actions else None)

    def save(self, folder: Path) -> None:
        meta = {"kind": "reward", "obs_dim": self.obs_dim, "act_dim": self.act_dim, "hidden": list(self.hidden),
                "ensemble": self.ensemble, "use_actions": self.use_actions,
                "discrete_actions": self.discrete_actions, **self.meta}
        if self.linear_term:
            meta["linear_term"] = True
        if self.is_image:
            meta.update(obs_shape=list(self.obs_shape), network="drex-cnn",
                        frame_mask=[list(r) for r in self.frame_mask])
        save_module(Path(folder), "model", self.state_dict(), meta)

    @classmethod
    def load(cls, path: str | Path) -> RewardModel:
        """Load a model saved by :meth:`save` (a folder, or the path of its ``model.json``)."""
        folder = Path(path)
        if folder.is_file() or folder.suffix in (".json", ".safetensors"):
            folder = folder.parent
        state, meta = load_module(folder, "model", "reward")
        try:
            model = cls(meta.get("obs_shape", meta["obs_dim"]), meta["act_dim"], meta["hidden"], meta["ensemble"],
                        meta["use_actions"], discrete_actions=bool(meta.get("discrete_actions", False)),
                        frame_mask=meta.get("frame_mask", ()), linear_term=bool(meta.get("linear_term", False)))
        except (KeyError, TypeError) as exc:
            raise LerpError(f"{folder}: model.json does not describe a reward model ({exc})") from None
        try:
            missing, unexpected = model.load_state_dict(state, strict=False)
        except RuntimeError as exc:
            raise LerpError(f"{folder}: the saved tensors do not fit the network in model.json ({exc})") from None
        # models saved before input clipping and the floor statistic lack these (defaults: no clip, 0)
        if unexpected or set(missing) - {"in_lo", "in_hi", "out_floor"}:
            raise LerpError(f"{folder}: model.safetensors does not match model.json (missing {missing}, "
                            f"unexpected {unexpected})")
        model.meta = {k: v for k, v in meta.items()
                      if k not in ("kind", "obs_dim", "act_dim", "hidden", "ensemble", "use_actions",
                                   "discrete_actions", "obs_shape", "network", "frame_mask", "linear_term")}
        return model.eval()


def fast_ensemble(model: RewardModel) -> Callable[[np.ndarray], np.ndarray]:
    """The ensemble as a function of raw inputs [N, ...] -> per-member rewards [M, N] for the RL hot path:
    :class:`FrozenEnsemble` (numpy, float32) for MLPs; for CNNs, where the convolutions and not the call
    overhead cost, the members fused into one network (:class:`lerp.nets.cnn.FusedCNNs`: one call, the
    input scaled and masked once) without autograd, in the arithmetic the model was trained in
    (``meta["precision"]``: bfloat16 autocast, outputs within 0.3% of float32's). A copy: later changes
    to ``model`` are not seen."""
    if not model.is_image:
        return FrozenEnsemble(model)
    bf16 = model.meta.get("precision") == "bfloat16"
    fused = FusedCNNs(list(model.members)).eval()

    def cnn(x: np.ndarray) -> np.ndarray:
        if len(x) > IMAGE_CHUNK:  # whole trajectories (the reward metrics): bounded memory, as the model's own
            return np.concatenate([cnn(x[i:i + IMAGE_CHUNK]) for i in range(0, len(x), IMAGE_CHUNK)], axis=1)
        with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            out: np.ndarray = fused(model.scaled_images(model._inputs(x, None)))[..., 0].float().numpy()
        return out
    return cnn


class FrozenEnsemble:
    """A read-only copy of a :class:`RewardModel` for the RL hot path: the members' weights stacked into
    float32 numpy arrays so that the whole ensemble is one batched matmul per layer. On the few
    observations of one vectorised step, numpy's per-call overhead is a fraction of torch's (about 100 us
    against 150 us for 3 x 2x256 members on 8 observations). ``__call__(x)`` on raw inputs [N, n_in]
    returns per-member rewards [M, N]."""

    def __init__(self, model: RewardModel) -> None:
        skips = [m for m in model.members if isinstance(m, LinearPlusMLP)]
        mlps = [m.mlp for m in skips] if skips else list(model.members)
        linears = [[mod for mod in m.modules() if isinstance(mod, nn.Linear)] for m in mlps]
        depth = len(linears[0])
        with torch.no_grad():
            # the linear term of LinearPlusMLP members, [M, n_in, 1] (None without one)
            self.skip = (np.ascontiguousarray(torch.stack([m.linear.weight.T for m in skips]).numpy())
                         if skips else None)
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
        if self.skip is not None:
            h = h + z @ self.skip
        return h[..., 0]


