"""Behavioural cloning: the initial policy pi_0 that noise is injected into (eq. 10).

A deterministic MLP regresses the demonstrator's actions (MSE, Adam, L2), with early stopping on
held-out demonstration steps: whole episodes are held out when there are several, so validation
measures generalisation to new states rather than to neighbours of training states.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from lerp.config import BCConfig
from lerp.errors import LerpError
from lerp.nets import mlp
from lerp.policies import BCPolicy
from lerp.trajectories import Trajectory


def train_bc(demos: Sequence[Trajectory], cfg: BCConfig, low: np.ndarray, high: np.ndarray,
             seed: int) -> tuple[BCPolicy, dict[str, Any]]:
    """Fit BC to ``demos`` and return the policy with its training history."""
    if not demos:
        raise LerpError("the demonstration set is empty")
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
    mean = x_tr.mean(0).astype(np.float32)
    std = (x_tr.std(0) + 1e-6).astype(np.float32)
    net = mlp(x_tr.shape[1], cfg.hidden, y_tr.shape[1])
    opt = torch.optim.Adam(net.parameters(), lr=cfg.learning_rate, weight_decay=cfg.weight_decay)
    xt = torch.as_tensor((x_tr - mean) / std, dtype=torch.float32)
    yt = torch.as_tensor(y_tr, dtype=torch.float32)
    xv = torch.as_tensor((x_va - mean) / std, dtype=torch.float32)
    yv = torch.as_tensor(y_va, dtype=torch.float32)
    best, best_state, bad, history = float("inf"), net.state_dict(), 0, []
    for epoch in range(cfg.max_epochs):
        net.train()
        perm_t = torch.as_tensor(rng.permutation(len(xt)))
        for i in range(0, len(xt), cfg.batch_size):
            idx = perm_t[i:i + cfg.batch_size]
            loss = torch.mean((net(xt[idx]) - yt[idx]) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
        net.eval()
        with torch.no_grad():
            val = float(torch.mean((net(xv) - yv) ** 2))
        history.append({"epoch": epoch, "val_mse": val})
        if val < best - 1e-6:
            best, bad = val, 0
            best_state = {k: v.clone() for k, v in net.state_dict().items()}
        else:
            bad += 1
            if bad >= cfg.patience:
                break
    net.load_state_dict(best_state)
    info = {"best_val_mse": best, "epochs": len(history), "train_steps": len(xt), "val_steps": len(xv),
            "history": history}
    return BCPolicy(net, mean, std, low, high, tuple(cfg.hidden)), info
