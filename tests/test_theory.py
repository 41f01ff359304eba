"""The theory lab: exact solvers are exact, Lemma 2 holds with noise on Q, and the tabular pipeline
(a fast test bed without RL noise) learns rewards that rank policies correctly."""

import numpy as np
import pytest
from scipy import stats

from lerp.theory.lab import (
    TabularConfig,
    eps_greedy,
    greedy,
    gridworld,
    learn_reward,
    lemma2_frequencies,
    policy_value,
    random_mdp,
    sample_trajectories,
    softmax_policy,
    tabular_method,
    tabular_pairs,
    total_variation,
    value_iteration,
)


def test_value_iteration_satisfies_bellman_and_policy_value_matches_monte_carlo():
    mdp = random_mdp(8, 3, np.random.default_rng(0), gamma=0.8)
    Q, V = value_iteration(mdp)
    np.testing.assert_allclose(Q, mdp.R + mdp.gamma * mdp.P @ Q.max(1), atol=1e-8)
    np.testing.assert_allclose(policy_value(mdp, greedy(Q)), V, atol=1e-7)
    pi = softmax_policy(Q, 3.0)
    v = policy_value(mdp, pi)
    s, a = sample_trajectories(mdp, pi, 4000, 60, np.random.default_rng(1))
    disc = mdp.gamma ** np.arange(60)
    mc = (mdp.R[s[:, :-1], a] * disc).sum(1)
    assert mc.mean() == pytest.approx(mdp.d0 @ v, abs=0.05)


def test_lemma2_with_gumbel_noise_on_q_is_softmax():
    mdp = gridworld(3)
    Q, _ = value_iteration(mdp)
    target = softmax_policy(Q, (1 - mdp.gamma) / 0.05)
    rng = np.random.default_rng(0)
    tv_small = total_variation(lemma2_frequencies(mdp, 0.05, 300, rng), target)
    tv_large = total_variation(lemma2_frequencies(mdp, 0.05, 20000, rng), target)
    assert tv_large < 0.02 and tv_large < tv_small


def test_noise_lowers_the_exact_value():
    mdp = random_mdp(10, 3, np.random.default_rng(2))
    Q, _ = value_iteration(mdp)
    values = [mdp.d0 @ policy_value(mdp, eps_greedy(greedy(Q), eta)) for eta in (0.0, 0.3, 0.6, 0.9)]
    assert all(a > b for a, b in zip(values, values[1:], strict=False))


@pytest.mark.parametrize("objective", ["drex", "lerp", "lerp-l"])
def test_tabular_rewards_rank_noisy_policies_correctly(objective):
    """The learned reward orders the eps-greedy policies of eq. (10) as the true reward does."""
    mdp = random_mdp(15, 3, np.random.default_rng(4))
    cfg = TabularConfig(n_pairs=1500, rollouts_per_level=8)
    rng = np.random.default_rng(0)
    Q, _ = value_iteration(mdp)
    pi0 = softmax_policy(Q, (1 - mdp.gamma) / cfg.demo_beta)
    states, etas = [], []
    for eta in cfg.noise_levels:
        s, _ = sample_trajectories(mdp, eps_greedy(pi0, eta), cfg.rollouts_per_level, cfg.horizon, rng)
        states.append(s)
        etas += [eta] * len(s)
    pairs = tabular_pairs(np.concatenate(states), np.asarray(etas), cfg, rng)
    r = learn_reward(mdp, cfg, objective, pairs, seed=0)
    R = np.repeat(r[:, None], mdp.n_actions, 1)
    levels = [0.0, 0.2, 0.4, 0.6, 0.8, 0.95]
    true_v = [mdp.d0 @ policy_value(mdp, eps_greedy(pi0, e)) for e in levels]
    learned_v = [mdp.d0 @ policy_value(mdp, eps_greedy(pi0, e), R) for e in levels]
    assert stats.spearmanr(true_v, learned_v)[0] > 0.9


def test_tabular_method_reports_values():
    res = tabular_method(random_mdp(10, 3, np.random.default_rng(5)), TabularConfig(n_pairs=300, updates=100), 0)
    v = res["value"]
    assert v["uniform"] < v["demonstrator"] < v["optimal"]
    assert set(res["objectives"]) == {"drex", "lerp", "lerp-l", "me-irl"}
    for r in res["objectives"].values():
        assert r["value"] <= v["optimal"] + 1e-9 and r["beats_demonstrator"] == (r["value"] > v["demonstrator"] + 1e-9)
    # on this MDP (seeded) the learned rewards of D-REX and LERP lead past the demonstrator, most of the way to
    # the optimum (7.61 and 7.63 of 7.70, the demonstrator 5.85): a broken reward or pair set would not
    for obj in ("drex", "lerp"):
        assert res["objectives"][obj]["value"] > v["demonstrator"] + 0.5 * (v["optimal"] - v["demonstrator"]), obj
        assert res["objectives"][obj]["reward_corr"] > 0.2, obj


@pytest.mark.slow  # minutes on a 2-core AVX2 machine
def test_lerp_theory_command(tmp_path):
    from lerp.cli import main

    assert main(["theory", "--out", str(tmp_path), "--mdps", "3"]) == 0
    text = (tmp_path / "report.md").read_text()
    assert "## Verdicts" in text and "Corollary 1" in text
    for png in ("lemma2.png", "lemma3.png", "method.png"):
        assert (tmp_path / png).stat().st_size > 1000
    import json

    rep = json.loads((tmp_path / "report.json").read_text())
    assert set(rep["method"]["objectives"]) == {"drex", "lerp", "lerp-l", "me-irl"}
    assert rep["lemma2"]["sampling"][-1]["tv"] < rep["lemma2"]["sampling"][0]["tv"]


def test_maxent_irl_makes_the_demonstrators_policy_optimal():
    """Exact ME-IRL on many demonstrations of a soft-optimal demonstrator: the learned reward's optimal
    policy is the true reward's on the states the demonstrator visits, and its soft policy is close to the
    demonstrator's."""
    from lerp.theory.lab import sample_trajectories, softmax_policy, value_iteration
    from lerp.theory.maxent import maxent_irl, soft_policy

    mdp = random_mdp(8, 3, np.random.default_rng(4))
    Q, _ = value_iteration(mdp)
    demo = softmax_policy(Q, 20.0)
    states, acts = sample_trajectories(mdp, demo, 200, 30, np.random.default_rng(0))
    r = maxent_irl(mdp, states, acts, updates=400, lr=0.2, l2=1e-4)
    Q_l, _ = value_iteration(mdp, np.repeat(r[:, None], mdp.n_actions, 1))
    visited = np.unique(states[:, :-1])
    agree = np.mean(Q_l[visited].argmax(1) == Q[visited].argmax(1))
    assert agree == 1.0
    pi = soft_policy(mdp, r)
    assert np.abs(pi[visited] - demo[visited]).max() < 0.15
    # and a reward it cannot tell apart: r + const gives the same soft policy (identified up to shaping)
    np.testing.assert_allclose(soft_policy(mdp, r + 3.0), pi, atol=1e-8)
