"""Behavioural cloning: the initial policy pi_0 that noise is injected into (eq. 10).

The loss comes from the action space: for a Box, a deterministic network regresses the demonstrator's
actions (MSE); for a Discrete space, a classifier is fitted by cross-entropy and acts greedily (the
D-REX Atari reference). Adam with L2, early stopping on held-out demonstration steps: whole episodes
are held out when there are several, so validation measures generalisation to new states rather than
to neighbours of training states. The best state is restored at the end. Image stacks (Atari) go to the
Nature-DQN CNN scaled to [0, 1] (one scale, 255, for every pixel; kept uint8 in memory and scaled per
minibatch), vectors to an MLP standardised per feature.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from lerp.config import BCConfig
from lerp.data.trajectories import Trajectory
from lerp.envs.base import is_discrete
from lerp.errors import LerpError
from lerp.nets import body_for, is_image
from lerp.policies import BCPolicy, bc_outputs


def train_bc(demos: Sequence[Trajectory], cfg: BCConfig, obs_space: Any, act_space: Any,
             seed: int, device: str | torch.device = "cpu") -> tuple[BCPolicy, dict[str, Any]]:
    """Fit BC to ``demos`` on ``device`` (:mod:`lerp.devices`; the network starts on the CPU, so from the same
    weights on any device, the data stays there and goes over a minibatch at a time) and return the policy, on
    the CPU, with its training history."""
    if not demos:
        raise LerpError("the demonstration set is empty")
    discrete = is_discrete(act_space)
    rng = np.random.default_rng(seed)
    torch.manual_seed(seed)
    order = rng.permutation(len(demos))
    n_val_eps = int(round(cfg.val_fraction * len(demos)))
    if len(demos) >= 3 and n_val_eps >= 1:
        val_ids, train_ids = set(order[:n_val_eps].tolist()), order[n_val_eps:]
        x_tr = np.concatenate([demos[i].obs[:-1] for i in train_ids])
        y_tr = np.concatenate([demos[i].acts for i in train_ids])
        x_va = np.concatenate([demos[i].obs[:-1] for i in sorted(val_ids)])
        y_va = np.concatenate([demos[i].acts for i in sorted(val_ids)])
    else:  # too few episodes: hold out a random share of steps
        x = np.concatenate([d.obs[:-1] for d in demos])
        y = np.concatenate([d.acts for d in demos])
        perm = rng.permutation(len(x))
        n_val = max(1, int(cfg.val_fraction * len(x)))
        x_va, y_va, x_tr, y_tr = x[perm[:n_val]], y[perm[:n_val]], x[perm[n_val:]], y[perm[n_val:]]
    if len(x_tr) == 0 or len(x_va) == 0:
        raise LerpError(f"bc.val_fraction={cfg.val_fraction} leaves {len(x_tr)} training and {len(x_va)} "
                        "validation steps; both need at least one")
    image = is_image(obs_space)
    if image:  # uint8 stacks: scaled per minibatch (a float32 copy of every frame would be 4x the memory)
        mean, std = np.zeros(1, np.float32), np.full(1, 255.0, np.float32)
        xt, xv = torch.as_tensor(x_tr), torch.as_tensor(x_va)
    else:
        x_tr = x_tr.reshape(len(x_tr), -1).astype(np.float32)
        x_va = x_va.reshape(len(x_va), -1).astype(np.float32)
        mean = x_tr.mean(0).astype(np.float32)
        std = (x_tr.std(0) + 1e-6).astype(np.float32)
        xt = torch.as_tensor((x_tr - mean) / std, dtype=torch.float32)
        xv = torch.as_tensor((x_va - mean) / std, dtype=torch.float32)

    def prep(x: torch.Tensor) -> torch.Tensor:
        x = x.to(device, non_blocking=True)
        return x.float() / 255.0 if image else x

    net = body_for(obs_space, 0, cfg.hidden, bc_outputs(act_space)).to(device)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.learning_rate, weight_decay=cfg.weight_decay)
    if discrete:
        yt = torch.as_tensor(y_tr - act_space.start, dtype=torch.long)
        yv = torch.as_tensor(y_va - act_space.start, dtype=torch.long)

        def loss_fn(out: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
            return torch.nn.functional.cross_entropy(out, y)
    else:
        yt = torch.as_tensor(y_tr.reshape(len(y_tr), -1), dtype=torch.float32)
        yv = torch.as_tensor(y_va.reshape(len(y_va), -1), dtype=torch.float32)

        def loss_fn(out: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
            return torch.mean((out - y) ** 2)
    best, bad, history = float("inf"), 0, []
    best_state = {k: v.clone() for k, v in net.state_dict().items()}
    for epoch in range(cfg.max_epochs):
        net.train()
        perm_t = torch.as_tensor(rng.permutation(len(xt)))
        for i in range(0, len(xt), cfg.batch_size):
            idx = perm_t[i:i + cfg.batch_size]
            loss = loss_fn(net(prep(xt[idx])), yt[idx].to(device, non_blocking=True))
            opt.zero_grad()
            loss.backward()
            opt.step()
        net.eval()
        with torch.no_grad():
            if image:  # the mean over chunks of held-out frames, weighted by their size
                chunks = range(0, len(xv), 1024)
                val = sum(float(loss_fn(net(prep(xv[i:i + 1024])), yv[i:i + 1024].to(device))) * len(yv[i:i + 1024])
                          for i in chunks) / len(yv)
            else:
                val = float(loss_fn(net(prep(xv)), yv.to(device)))
        history.append({"epoch": epoch, "val_loss": val})
        if val < best - 1e-6:
            best, bad = val, 0
            best_state = {k: v.clone() for k, v in net.state_dict().items()}
        else:
            bad += 1
            if bad >= cfg.patience:
                break
    net.load_state_dict(best_state)
    net.cpu()  # the policy acts, and is saved, on the CPU
    info = {"loss": "cross-entropy" if discrete else "mse", "best_val_loss": best, "epochs": len(history),
            "train_steps": len(xt), "val_steps": len(xv), "history": history}
    return BCPolicy(net, mean, std, obs_space, act_space, tuple(cfg.hidden), sample=cfg.sample), info


class DemonstrationMMD:
    """Squared maximum mean discrepancy of a policy's states to the demonstrations' states.

    The model selection of ``bc.candidates``: early stopping (above) asks how well BC predicts held-out
    demonstration actions, this asks where BC's own episodes go, which is what its noise-injected rollouts
    (eq. 10) rank. Built once from the demonstrations, so that every candidate is measured against the same
    reference: their per-feature mean and std standardise both sets, up to ``n`` demonstration states are
    drawn once without replacement, and the Gaussian kernel exp(-|x - y|^2 / h) takes h, the median squared
    distance between those draws (Gretton et al. 2012, the median heuristic on the reference alone: a
    bandwidth taken from the pooled sets would widen for a far candidate and hide how far it is). Calling it
    with a policy's states draws up to ``n`` of them and returns the biased (V-statistic) estimate of MMD^2:
    0 for the same sample, rising to at most 2 as the sets separate. Reads no reward.
    """

    def __init__(self, demo_states: np.ndarray, rng: np.random.Generator, n: int = 1000) -> None:
        y = np.asarray(demo_states, dtype=np.float64)
        if len(y) == 0:
            raise LerpError("demonstration MMD needs demonstration states, got none")
        self.n, self.shape = n, y.shape[1:]
        y = y.reshape(len(y), -1)
        self.mean, self.std = y.mean(0), y.std(0) + 1e-6
        self.ref = (y[rng.choice(len(y), min(n, len(y)), replace=False)] - self.mean) / self.std
        d2 = self._sq_dist(self.ref, self.ref)
        self.h = max(float(np.median(d2[np.triu_indices(len(self.ref), 1)])) if len(self.ref) > 1 else 1.0, 1e-12)
        self.k_ref = float(np.exp(-d2 / self.h).mean())

    @staticmethod
    def _sq_dist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.maximum((a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * a @ b.T, 0.0)

    def __call__(self, states: np.ndarray, rng: np.random.Generator) -> float:
        x = np.asarray(states, dtype=np.float64)
        if len(x) == 0 or x.shape[1:] != self.shape:
            raise LerpError(f"demonstration MMD needs non-empty states of shape {self.shape}, got {x.shape}")
        x = (x.reshape(len(x), -1)[rng.choice(len(x), min(self.n, len(x)), replace=False)] - self.mean) / self.std
        k_xx = float(np.exp(-self._sq_dist(x, x) / self.h).mean())
        k_xy = float(np.exp(-self._sq_dist(x, self.ref) / self.h).mean())
        return k_xx + self.k_ref - 2.0 * k_xy


def demonstration_mmd(states: np.ndarray, demo_states: np.ndarray, rng: np.random.Generator,
                      n: int = 1000) -> float:
    """:class:`DemonstrationMMD` of ``states`` in one call (the reference drawn from ``rng`` first)."""
    return DemonstrationMMD(demo_states, rng, n)(states, rng)
