"""Exact maximum-(causal-)entropy IRL on a tabular MDP (Ziebart et al. 2008; 2010).

The demonstrator is modelled as soft-optimal for a state reward r [S]: with soft value iteration

    Q(s, a) = r(s) + gamma sum_s' P(s'|s, a) V(s'),     V(s) = log sum_a exp Q(s, a),

pi_r(a|s) = exp(Q(s, a) - V(s)). ME-IRL chooses r to maximise the log-likelihood of the demonstrations'
(state, action) pairs under pi_r (equivalently: to match their feature expectations), minus
``l2 |r|^2``. Here the likelihood is differentiated exactly through the soft value iteration (torch
autograd, iterated to convergence), so on a small MDP nothing is sampled but the demonstrations. As for
every IRL method, r is identified only up to what leaves the soft-optimal policy unchanged (a constant,
potential-based shaping): compare the policies it makes, not the numbers.
"""

from __future__ import annotations

import numpy as np
import torch

from lerp.theory.mdp import MDP


def soft_value_iteration(mdp: MDP, r: torch.Tensor, iters: int | None = None, tol: float = 1e-8) -> torch.Tensor:
    """Soft Q [S, A] of the state reward ``r`` [S] (differentiable); ``iters`` caps the iterations."""
    P = torch.as_tensor(mdp.P, dtype=r.dtype)
    V = torch.zeros(mdp.n_states, dtype=r.dtype)
    cap = iters if iters is not None else int(np.ceil(np.log(tol) / np.log(mdp.gamma))) + 50
    for _ in range(cap):
        Q = r[:, None] + mdp.gamma * P @ V
        V_new = torch.logsumexp(Q, dim=1)
        if iters is None and float((V_new - V).detach().abs().max()) < tol:  # a test, not part of the graph
            V = V_new
            break
        V = V_new
    return r[:, None] + mdp.gamma * P @ V


def soft_policy(mdp: MDP, r: np.ndarray) -> np.ndarray:
    """pi_r [S, A] of a state reward."""
    with torch.no_grad():
        Q = soft_value_iteration(mdp, torch.as_tensor(r, dtype=torch.float64))
        return torch.softmax(Q, dim=1).numpy()


def maxent_irl(mdp: MDP, states: np.ndarray, acts: np.ndarray, updates: int = 300, lr: float = 0.1,
               l2: float = 1e-3) -> np.ndarray:
    """The state reward [S] that maximises the demonstrations' log-likelihood under its soft-optimal policy.

    ``states`` [n, H+1] and ``acts`` [n, H] as :func:`lerp.theory.lab.sample_trajectories` returns them;
    the counts of (s, a) are all the likelihood needs."""
    counts = np.zeros((mdp.n_states, mdp.n_actions))
    np.add.at(counts, (states[:, :-1].ravel(), acts.ravel()), 1.0)
    c = torch.as_tensor(counts / counts.sum())
    r = torch.zeros(mdp.n_states, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.Adam([r], lr=lr)
    for _ in range(updates):
        log_pi = torch.log_softmax(soft_value_iteration(mdp, r), dim=1)
        loss = -(c * log_pi).sum() + l2 * (r ** 2).sum()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return r.detach().numpy()
