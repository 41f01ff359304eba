"""Theory lab: the paper's lemmas checked exactly on small MDPs that can be solved.

* Lemma 2: Gumbel noise makes a greedy demonstrator a softmax policy with lambda = 1/beta_hat.
* Lemma 3 / Corollary 1: the value gap between two noise coefficients against sqrt(beta_i - beta_j)
  and sqrt(log eta_i - log eta_j), and against the linear alternative.
* The whole method on a tabular MDP: a Gumbel-noisy demonstrator -> demonstrations -> tabular BC ->
  eps-greedy noise levels (eq. 10) -> ranked pairs -> reward learning through the same
  :func:`lerp.preference_loss` as the deep pipeline -> the optimal policy of the learned reward ->
  its exact true value against the demonstrator's.

Everything is exact linear algebra (value iteration, policy evaluation by a linear solve) except the
sampling the paper's statements are about.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from lerp.data.pairs import DEFAULT_ETA_FLOOR
from lerp.rewards.objectives import preference_loss
from lerp.theory.maxent import maxent_irl
from lerp.theory.mdp import MDP

OBJECTIVES = ("drex", "lerp", "lerp-l")
"""The noise-weighted objectives the lab compares (LESS weighs by snippet features, which tabular states lack)."""


def random_mdp(n_states: int, n_actions: int, rng: np.random.Generator, gamma: float = 0.9,
               branching: int = 3, state_reward: bool = True) -> MDP:
    """A random MDP: each (s, a) leads to ``branching`` random successors with Dirichlet(1) weights;
    rewards are uniform in [0, 1] per state (``state_reward``) or per state-action."""
    P = np.zeros((n_states, n_actions, n_states))
    for s in range(n_states):
        for a in range(n_actions):
            succ = rng.choice(n_states, size=min(branching, n_states), replace=False)
            P[s, a, succ] = rng.dirichlet(np.ones(len(succ)))
    R = np.repeat(rng.uniform(0, 1, size=(n_states, 1)), n_actions, 1) if state_reward \
        else rng.uniform(0, 1, size=(n_states, n_actions))
    return MDP(P, R, np.full(n_states, 1.0 / n_states), gamma, f"random-{n_states}x{n_actions}")


def gridworld(size: int = 5, slip: float = 0.1, gamma: float = 0.9) -> MDP:
    """A size x size grid, 4 moves (slipping to a random move with probability ``slip``), reward 1 in
    the far corner, 0 elsewhere, start in the near corner."""
    n = size * size
    moves = [(-1, 0), (1, 0), (0, -1), (0, 1)]
    P = np.zeros((n, 4, n))
    for s in range(n):
        r, c = divmod(s, size)
        for a in range(4):
            for b, (dr, dc) in enumerate(moves):
                p = (1 - slip) * (a == b) + slip / 4
                nr, nc = min(max(r + dr, 0), size - 1), min(max(c + dc, 0), size - 1)
                P[s, a, nr * size + nc] += p
    R = np.zeros((n, 4))
    R[n - 1, :] = 1.0
    d0 = np.zeros(n)
    d0[0] = 1.0
    return MDP(P, R, d0, gamma, f"grid-{size}x{size}")


def value_iteration(mdp: MDP, R: np.ndarray | None = None, tol: float = 1e-10) -> tuple[np.ndarray, np.ndarray]:
    """Q*, V* of ``mdp`` (with reward ``R`` [S, A] if given) to tolerance ``tol``."""
    R = mdp.R if R is None else R
    V = np.zeros(mdp.n_states)
    while True:
        Q = R + mdp.gamma * mdp.P @ V
        V_new = Q.max(1)
        if np.max(np.abs(V_new - V)) < tol:
            return Q, V_new
        V = V_new


def policy_value(mdp: MDP, pi: np.ndarray, R: np.ndarray | None = None) -> np.ndarray:
    """Exact V^pi [S] of a stochastic policy pi [S, A]: solve (I - gamma P_pi) V = r_pi."""
    R = mdp.R if R is None else R
    P_pi = np.einsum("sa,sat->st", pi, mdp.P)
    r_pi = np.sum(pi * R, axis=1)
    return np.linalg.solve(np.eye(mdp.n_states) - mdp.gamma * P_pi, r_pi)


def softmax_policy(Q: np.ndarray, lam: float) -> np.ndarray:
    """Eq. (6): pi(a|s) proportional to exp(lambda Q(s, a))."""
    z = lam * (Q - Q.max(1, keepdims=True))
    e = np.exp(z)
    return e / e.sum(1, keepdims=True)


def eps_greedy(pi: np.ndarray, eta: float) -> np.ndarray:
    """Eq. (10): eta U + (1 - eta) pi."""
    return eta / pi.shape[1] + (1 - eta) * pi


def greedy(Q: np.ndarray) -> np.ndarray:
    pi = np.zeros_like(Q)
    pi[np.arange(len(Q)), Q.argmax(1)] = 1.0
    return pi


# ---------------------------------------------------------------------------------------------------------
# Lemma 2


def lemma2_frequencies(mdp: MDP, beta: float, n_samples: int, rng: np.random.Generator,
                       mode: str = "q") -> np.ndarray:
    """Empirical action frequencies [S, A] of a greedy demonstrator under Gumbel(0, beta) reward noise.

    ``mode="q"``: Lemma 1's approximation taken as exact, Q~ = Q* + beta_hat eps with beta_hat =
    beta / (1 - gamma): by the Gumbel-max trick the frequencies converge to softmax(Q* / beta_hat).
    ``mode="reward"``: the noise is on the reward, r~ = r + beta eps with eps drawn afresh for every
    (s, a) in each sample, the noisy MDP is solved exactly and its greedy action taken. This is the
    setting the lemma describes; its gap to the softmax shows where Lemma 1 breaks.
    """
    S, A = mdp.n_states, mdp.n_actions
    counts = np.zeros((S, A))
    if mode == "q":
        Q, _ = value_iteration(mdp)
        beta_hat = beta / (1 - mdp.gamma)
        for _ in range(n_samples):
            a = (Q + beta_hat * rng.gumbel(0.0, 1.0, size=(S, A))).argmax(1)
            counts[np.arange(S), a] += 1
    else:
        for _ in range(n_samples):
            Qn, _ = value_iteration(mdp, mdp.R + beta * rng.gumbel(0.0, 1.0, size=(S, A)), tol=1e-7)
            counts[np.arange(S), Qn.argmax(1)] += 1
    return counts / n_samples


def total_variation(p: np.ndarray, q: np.ndarray) -> float:
    """Mean over states of the total variation distance between two policies [S, A]."""
    return float(0.5 * np.abs(p - q).sum(1).mean())


# ---------------------------------------------------------------------------------------------------------
# Lemma 3 and Corollary 1


def fit_proportional(x: np.ndarray, y: np.ndarray) -> dict[str, float]:
    """Least-squares fit y = c x through the origin ("proportional to"); R^2 against the mean of y."""
    c = float(np.dot(x, y) / np.dot(x, x))
    ss_res = float(np.sum((y - c * x) ** 2))
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    return {"c": c, "r2": 1 - ss_res / ss_tot if ss_tot > 0 else float("nan"), "rmse": float(np.sqrt(ss_res / len(y)))}


def value_gaps(mdp: MDP, values: dict[float, np.ndarray]) -> list[dict[str, float]]:
    """sup_s V^{pi_j}(s) - V^{pi_i}(s) for every pair of noise coefficients i > j."""
    keys = sorted(values)
    rows = []
    for i in keys:
        for j in keys:
            if i > j:
                rows.append({"i": i, "j": j, "gap": float(np.max(values[j] - values[i]))})
    return rows


def lemma3(mdp: MDP, betas: np.ndarray, etas: np.ndarray) -> dict[str, Any]:
    """Exact value gaps over a grid of Gumbel noise coefficients (softmax demonstrators, Lemma 2) and of
    eps-greedy noise levels on the optimal policy (eq. 10), with sqrt and linear fits."""
    Q, _ = value_iteration(mdp)
    vb = {float(b): policy_value(mdp, softmax_policy(Q, (1 - mdp.gamma) / b)) for b in betas}
    gb = value_gaps(mdp, vb)
    d = np.array([g["i"] - g["j"] for g in gb])
    y = np.array([g["gap"] for g in gb])
    small = np.array([g["i"] <= 0.2 for g in gb])
    beta_fits = {"sqrt": fit_proportional(np.sqrt(d), y), "linear": fit_proportional(d, y),
                 "sqrt_small": fit_proportional(np.sqrt(d[small]), y[small]),
                 "linear_small": fit_proportional(d[small], y[small])}
    pi_star = greedy(Q)
    ve = {float(e): policy_value(mdp, eps_greedy(pi_star, float(e))) for e in etas}
    ge = value_gaps(mdp, ve)
    de = np.array([g["i"] - g["j"] for g in ge])
    dl = np.array([np.log(g["i"]) - np.log(g["j"]) for g in ge])
    ye = np.array([g["gap"] for g in ge])
    small_e = np.array([g["i"] <= 0.3 for g in ge])
    eta_fits = {"sqrt_log": fit_proportional(np.sqrt(dl), ye), "linear": fit_proportional(de, ye),
                "sqrt_linear": fit_proportional(np.sqrt(de), ye),
                "sqrt_log_small": fit_proportional(np.sqrt(dl[small_e]), ye[small_e]),
                "linear_small": fit_proportional(de[small_e], ye[small_e])}
    return {"beta_gaps": gb, "beta_fits": beta_fits, "eta_gaps": ge, "eta_fits": eta_fits}


# ---------------------------------------------------------------------------------------------------------
# The whole method on a tabular MDP


@dataclass(frozen=True)
class TabularConfig:
    """The tabular pipeline's settings."""

    demo_beta: float = field(default=0.1, metadata={"help": "Gumbel noise coefficient of the demonstrator"})
    n_demos: int = field(default=5, metadata={"help": "demonstrations"})
    horizon: int = field(default=50, metadata={"help": "episode length"})
    noise_levels: tuple[float, ...] = field(default=tuple(round(0.05 * i, 2) for i in range(20)),
                                            metadata={"help": "eps-greedy levels (eq. 10)"})
    rollouts_per_level: int = field(default=5, metadata={"help": "rollouts per level"})
    n_pairs: int = field(default=1000, metadata={"help": "ranked snippet pairs"})
    snippet_len: int = field(default=20, metadata={"help": "snippet length"})
    updates: int = field(default=300, metadata={"help": "Adam steps on the whole pair set"})
    lr: float = field(default=0.05, metadata={"help": "Adam learning rate"})
    l2: float = field(default=1e-3, metadata={"help": "L2 penalty on the reward table"})
    eta_floor: float = field(default=DEFAULT_ETA_FLOOR, metadata={"help": "eta floor of the LERP weight"})


def sample_trajectories(mdp: MDP, pi: np.ndarray, n: int, horizon: int, rng: np.random.Generator
                        ) -> tuple[np.ndarray, np.ndarray]:
    """States [n, H+1] and actions [n, H] of n episodes of pi."""
    S, A = mdp.n_states, mdp.n_actions
    states = np.zeros((n, horizon + 1), dtype=np.int64)
    acts = np.zeros((n, horizon), dtype=np.int64)
    states[:, 0] = rng.choice(S, size=n, p=mdp.d0)
    cum_pi = np.cumsum(pi, 1)
    cum_P = np.cumsum(mdp.P, 2)
    for t in range(horizon):
        s = states[:, t]
        a = np.minimum((rng.random(n)[:, None] > cum_pi[s]).sum(1), A - 1)
        acts[:, t] = a
        states[:, t + 1] = np.minimum((rng.random(n)[:, None] > cum_P[s, a]).sum(1), S - 1)
    return states, acts


def tabular_bc(mdp: MDP, states: np.ndarray, acts: np.ndarray, smoothing: float = 0.1) -> np.ndarray:
    """Count-based BC with additive smoothing; unvisited states act uniformly."""
    counts = np.full((mdp.n_states, mdp.n_actions), smoothing)
    np.add.at(counts, (states[:, :-1].ravel(), acts.ravel()), 1.0)
    return counts / counts.sum(1, keepdims=True)


def learn_reward(mdp: MDP, cfg: TabularConfig, objective: str, pairs: dict[str, np.ndarray], seed: int) -> np.ndarray:
    """A reward table r [S] trained on the pairs with :func:`lerp.preference_loss`."""
    torch.manual_seed(seed)
    r = torch.zeros(mdp.n_states, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.Adam([r], lr=cfg.lr)
    # a snippet's return is (visit counts) @ r: build the count matrices once
    counts = []
    for key in ("states_better", "states_worse"):
        c = np.zeros((len(pairs[key]), mdp.n_states))
        np.add.at(c, (np.repeat(np.arange(len(c)), pairs[key].shape[1]), pairs[key].ravel()), 1.0)
        counts.append(torch.as_tensor(c))
    cb, cw = counts
    eb, ew = torch.as_tensor(pairs["eta_better"]), torch.as_tensor(pairs["eta_worse"])
    for _ in range(cfg.updates):
        loss = preference_loss(cb @ r, cw @ r, eb, ew, objective, cfg.eta_floor).mean()
        loss = loss + cfg.l2 * (r ** 2).sum()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return r.detach().numpy()


def tabular_pairs(states: np.ndarray, etas: np.ndarray, cfg: TabularConfig, rng: np.random.Generator
                  ) -> dict[str, np.ndarray]:
    """Ranked snippet pairs over tabular rollouts (states of s_{t+1}, as in the deep pipeline)."""
    n, H = states.shape[0], states.shape[1] - 1
    out: dict[str, list[Any]] = {"states_better": [], "states_worse": [], "eta_better": [], "eta_worse": []}
    while len(out["eta_better"]) < cfg.n_pairs:
        i, j = rng.integers(n, size=2)
        if etas[i] == etas[j]:
            continue
        b, w = (i, j) if etas[i] < etas[j] else (j, i)
        sw = int(rng.integers(0, H - cfg.snippet_len + 1))
        sb = int(rng.integers(sw, H - cfg.snippet_len + 1))  # progress prior
        out["states_better"].append(states[b, 1 + sb:1 + sb + cfg.snippet_len])
        out["states_worse"].append(states[w, 1 + sw:1 + sw + cfg.snippet_len])
        out["eta_better"].append(etas[b])
        out["eta_worse"].append(etas[w])
    return {k: np.asarray(v) for k, v in out.items()}


def tabular_method(mdp: MDP, cfg: TabularConfig, seed: int, objectives: tuple[str, ...] = OBJECTIVES,
                   maxent: bool = True) -> dict[str, Any]:
    """The whole method on one MDP; returns demonstrator, BC and per-objective learned-policy values, and
    (``maxent``) those of exact ME-IRL on the same demonstrations (:mod:`lerp.theory.maxent`)."""
    rng = np.random.default_rng(seed)
    Q, V = value_iteration(mdp)
    beta_hat = cfg.demo_beta / (1 - mdp.gamma)
    pi_demo = softmax_policy(Q, 1 / beta_hat)  # Lemma 2's demonstrator
    demo_s, demo_a = sample_trajectories(mdp, pi_demo, cfg.n_demos, cfg.horizon, rng)
    pi_bc = tabular_bc(mdp, demo_s, demo_a)
    all_s, all_eta = [], []
    for eta in cfg.noise_levels:
        s, _ = sample_trajectories(mdp, eps_greedy(pi_bc, eta), cfg.rollouts_per_level, cfg.horizon, rng)
        all_s.append(s)
        all_eta += [eta] * len(s)
    states, etas = np.concatenate(all_s), np.asarray(all_eta)
    pairs = tabular_pairs(states, etas, cfg, rng)
    d0 = mdp.d0
    value = {"optimal": float(d0 @ V), "demonstrator": float(d0 @ policy_value(mdp, pi_demo)),
             "bc": float(d0 @ policy_value(mdp, pi_bc)),
             "uniform": float(d0 @ policy_value(mdp, np.full_like(pi_demo, 1 / mdp.n_actions)))}
    true_r = mdp.R.mean(1)
    result: dict[str, Any] = {"value": value, "objectives": {}}
    for obj in objectives:
        r = learn_reward(mdp, cfg, obj, pairs, seed)
        R_learned = np.repeat(r[:, None], mdp.n_actions, 1)
        Q_l, _ = value_iteration(mdp, R_learned, tol=1e-9)
        v = float(d0 @ policy_value(mdp, greedy(Q_l)))
        corr = float(np.corrcoef(r, true_r)[0, 1]) if np.ptp(r) > 0 and np.ptp(true_r) > 0 else float("nan")
        result["objectives"][obj] = {"value": v, "beats_demonstrator": v > value["demonstrator"] + 1e-9,
                                     "reward_corr": corr, "reward": r.tolist()}
    if maxent:  # ME-IRL from the demonstrations alone (no noise, no pairs): Table 2's ME-IRL column, exactly
        r = maxent_irl(mdp, demo_s, demo_a)
        Q_l, _ = value_iteration(mdp, np.repeat(r[:, None], mdp.n_actions, 1), tol=1e-9)
        v = float(d0 @ policy_value(mdp, greedy(Q_l)))
        corr = float(np.corrcoef(r, true_r)[0, 1]) if np.ptp(r) > 0 and np.ptp(true_r) > 0 else float("nan")
        result["objectives"]["me-irl"] = {"value": v, "beats_demonstrator": v > value["demonstrator"] + 1e-9,
                                          "reward_corr": corr, "reward": r.tolist()}
    return result
