"""Correlation and preference-accuracy code against hand-computed values; the summary table."""

import json

import numpy as np
import pytest

from lerp.analysis.metrics import correlation, preference_accuracy
from lerp.analysis.summary import summarize
from lerp.outcome import verdict


def test_correlation_hand_computed():
    # x = 1..4, y = 2, 4, 5, 9: mean 2.5 / 5; cov = (-1.5*-3 + -.5*-1 + .5*0 + 1.5*4)/4 = 11/4
    # var x = 5/4, var y = (9 + 1 + 0 + 16)/4 = 26/4 -> r = 11 / sqrt(5 * 26)
    c = correlation([1, 2, 3, 4], [2, 4, 5, 9])
    assert c["pearson"] == pytest.approx(11 / np.sqrt(130))
    assert c["spearman"] == pytest.approx(1.0)
    assert c["n"] == 4
    assert np.isnan(correlation([1, 1, 1], [1, 2, 3])["pearson"])
    assert np.isnan(correlation([1, 2], [1, 2])["pearson"])


def test_preference_accuracy_entire_and_similar():
    correct = np.array([True, False, True, True, False, True])
    eb = np.array([0.1, 0.05, 0.2, 0.0, 0.5, 0.3])
    ew = np.array([0.2, 0.5, 0.3, 0.95, 0.55, 0.9])
    acc = preference_accuracy(correct, eb, ew, eta_floor=0.01)
    assert acc["entire"] == pytest.approx(4 / 6)
    assert acc["similar"] == 0.0  # the closest pair (0.5 vs 0.55) is the wrong one
    assert acc["n_similar"] == 1


def report(seed, demos_mean, rl_mean, progress, demos_progress=10.0):
    return {"task": "Hopper-v5", "objective": "lerp", "seed": seed, "_path": f"r{seed}",
            "demos": {"mean": demos_mean, "best": demos_mean + 10, "mean_progress": demos_progress},
            "bc": {"mean": 1.0}, "random": {"mean": 0.0},
            "rl": {"mean": rl_mean, "std": 1.0, "mean_length": 1000, "mean_progress": progress},
            "timing": {"rl": 60.0}}


def test_verdicts_name_standing_still():
    assert verdict(report(0, 100, 90, 5)).startswith("does not beat")
    assert "only by surviving" in verdict(report(0, 100, 150, 0.2))
    assert "and their best" in verdict(report(0, 100, 150, 20))


def test_summary_groups_seeds():
    md, data = summarize([report(0, 100, 150, 20), report(1, 100, 50, 20)])
    row = data["groups"][0]
    assert row["wins"] == 1 and row["rl"] == [150, 50]
    assert "100.0 +- 70.7" in md  # the sample std over seeds
    json.dumps(data)


def test_reward_metrics_better_set_is_the_unseen_above_the_demos_best():
    """'better' = the unseen trajectories whose true return beats the best demonstration."""
    from lerp import RewardModel
    from lerp.analysis.metrics import reward_metrics
    from lerp.data.pairs import PairSet
    from lerp.data.trajectories import Trajectory

    rng = np.random.default_rng(0)

    def traj(ret, eta=float("nan")):
        return Trajectory(obs=rng.normal(size=(11, 3)).astype(np.float32), acts=np.zeros((10, 1), np.float32),
                          rews=np.full(10, ret / 10), eta=eta)

    demos = [traj(5.0), traj(7.0)]
    unseen = [traj(r) for r in (2.0, 6.0, 8.0, 9.0, 12.0)]
    held = [traj(3.0, 0.0), traj(1.0, 0.5), traj(0.0, 1.0)]
    pairs = PairSet(better=np.array([0]), worse=np.array([1]), start_better=np.array([0]),
                    start_worse=np.array([0]), length_better=np.array([5]), length_worse=np.array([5]),
                    eta_better=np.array([0.0]), eta_worse=np.array([0.5]), member=np.array([-1]),
                    stride=np.array([1]))
    m = reward_metrics(RewardModel(3, 1, (8,), 1), held, pairs, demos, unseen)
    assert m["points_better"]["true"] == pytest.approx([8.0, 9.0, 12.0])
    assert len(m["points_unseen"]["true"]) == 5


def test_correlations_are_those_of_the_reward_ppo_optimises():
    """With the RL-time reward (members scaled by different stds, minus a control penalty) the headline
    correlation is of that reward's returns; the raw ensemble mean's is beside it as raw_*."""
    import torch
    from gymnasium import spaces

    from lerp import RewardModel
    from lerp.analysis.metrics import correlation, reward_metrics
    from lerp.data.pairs import PairSet
    from lerp.data.trajectories import Trajectory
    from lerp.rewards.normalizers import LearnedReward

    rng = np.random.default_rng(1)
    trajs = [Trajectory(obs=rng.normal(size=(21, 3)).astype(np.float32),
                        acts=rng.uniform(-1, 1, size=(20, 2)).astype(np.float32), rews=rng.normal(size=20), eta=e)
             for e in (0.0, 0.3, 0.6, 0.9) for _ in range(3)]
    torch.manual_seed(0)
    model = RewardModel(3, 2, (8,), 2)
    model.out_std.copy_(torch.tensor([0.1, 10.0]))
    rl = LearnedReward(model, "scale", ctrl_cost=2.0, act_space=spaces.Box(-1, 1, (2,)))
    pairs = PairSet(better=np.array([0]), worse=np.array([9]), start_better=np.array([0]), start_worse=np.array([0]),
                    length_better=np.array([5]), length_worse=np.array([5]), eta_better=np.array([0.0]),
                    eta_worse=np.array([0.9]), member=np.array([-1]), stride=np.array([1]))
    m = reward_metrics(model, trajs, pairs, trajs[:3], rl_reward=rl)
    by_hand = [(model.predict_members(t.obs[1:]) / np.array([[0.1], [10.0]])).mean(0).sum()
               - 2.0 * np.sum(t.acts ** 2) for t in trajs]
    assert m["corr_synthetic"] == pytest.approx(correlation(by_hand, [t.ret for t in trajs])["pearson"], rel=1e-4)
    raw = [model.predict_return(t) for t in trajs]
    assert m["raw_corr_synthetic"] == pytest.approx(correlation(raw, [t.ret for t in trajs])["pearson"], rel=1e-4)
    assert m["reward_for_metrics"] == "rl" and abs(m["corr_synthetic"] - m["raw_corr_synthetic"]) > 1e-3


def test_verdicts_know_which_tasks_can_be_won_by_surviving():
    """HalfCheetah cannot fall, and on CartPole surviving is the task: neither is 'only by surviving'."""
    cheetah = {**report(0, 100, 150, 0.2), "task": "HalfCheetah-v5"}
    assert "only by surviving" not in verdict(cheetah) and verdict(cheetah).startswith("beats")
    pole = {**report(0, 100, 150, 0.2), "task": "CartPole-v1", "progress_label": "steps balanced"}
    assert "only by surviving" not in verdict(pole)
    assert "only by surviving" in verdict(report(0, 100, 150, 0.2))  # Hopper-v5: it can


def test_verdict_numbers_never_read_minus_zero():
    r = report(0, -0.3, 0.2, 5.0)
    r["task"] = "HalfCheetah-v5"
    assert "(0.2 vs -0.3)" in verdict(r)
    r = report(0, -0.04, -0.2, 5.0)
    assert "(-0.2 vs 0.0)" in verdict(r)


def test_freeze_note_flags_a_lucky_freeze_test_only():
    """HalfCheetah-v5 seed 5 (quick): the test read 515 over 3 episodes against a target of 500, and the
    demonstrations averaged -317; a demonstrator that reached its target, or one frozen at its step budget
    without a target, gets no note."""
    from lerp.pipeline.report import freeze_note

    lucky = {"eval_return": 515.3, "target_return": 500, "reached_target": True}
    note = freeze_note(lucky, -316.8, 3)
    assert note is not None and "515.3 over 3 episodes" in note and "-316.8" in note
    assert freeze_note(lucky, 620.0, 3) is None
    assert freeze_note({"eval_return": 90.0, "target_return": 500, "reached_target": False}, 80.0, 3) is None
    assert freeze_note({"eval_return": 90.0, "target_return": None, "reached_target": False}, 80.0, 3) is None
    # Space Invaders seed 0 (quick, confirmed over 16 more games): 260.6 over 8, 259.0 over 24; demonstrations 226.5
    confirmed = {"eval_return": 260.625, "confirmed_return": 258.958, "target_return": 250, "reached_target": True}
    note = freeze_note(confirmed, 226.5, 8, 16)
    assert note is not None and "260.6 over 8 episodes, 259.0 over 24 with its confirmation" in note
    assert "more --confirm-episodes" in note


def test_pipeline_preference_accuracy_on_a_known_reward():
    """The accuracy the reward stage and `lerp analyze` report (``reward_metrics``: snippet sums of the test
    pairs, better > worse), on a reward that is the first input: it ranks 2 of 3 pairs right, for the reward PPO
    optimises (here scaled, minus nothing) and for the raw ensemble mean alike."""
    import torch

    from lerp import RewardModel
    from lerp.analysis.metrics import reward_metrics
    from lerp.data.pairs import PairSet
    from lerp.data.trajectories import Trajectory
    from lerp.rewards.normalizers import LearnedReward

    model = RewardModel(2, 1, hidden=(), ensemble=1, in_mean=np.zeros(2), in_std=np.ones(2))
    with torch.no_grad():
        model.members[0][0].weight.copy_(torch.tensor([[1.0, 0.0]]))
        model.members[0][0].bias.fill_(0.0)
        model.out_std.fill_(2.0)

    def traj(level, eta):  # r = level at every step; the true reward falls with eta
        obs = np.column_stack([np.full(11, level), np.zeros(11)]).astype(np.float32)
        return Trajectory(obs=obs, acts=np.zeros((10, 1), np.float32), rews=np.full(10, 1.0 - eta), eta=eta)

    held = [traj(3.0, 0.0), traj(1.0, 0.5), traj(2.0, 1.0)]  # the reward swaps the two noisier ones
    n = 3
    pairs = PairSet(better=np.array([0, 1, 0]), worse=np.array([1, 2, 2]), start_better=np.array([0, 2, 4]),
                    start_worse=np.array([1, 0, 3]), length_better=np.full(n, 5), length_worse=np.full(n, 5),
                    eta_better=np.array([0.0, 0.5, 0.0]), eta_worse=np.array([0.5, 1.0, 1.0]),
                    member=np.full(n, -1), stride=np.ones(n, int))
    m = reward_metrics(model, held, pairs, held[:1], rl_reward=LearnedReward(model, "scale"))
    assert m["pref_acc_entire"] == pytest.approx(2 / 3) and m["raw_pref_acc_entire"] == pytest.approx(2 / 3)
    assert m["pref_acc_similar"] == 0.0  # the pair closest in log eta (0.5 vs 1.0) is the wrong one
    assert m["corr_synthetic"] == pytest.approx(np.corrcoef([30.0, 10.0, 20.0], [10.0, 5.0, 0.0])[0, 1])


def test_summary_reports_one_mode_and_never_averages_two():
    """Runs evaluated stochastically first give that value; one evaluated deterministically first gives its
    other_mode (stochastic) value; a report that kept one mode only is named, not relabelled."""
    def run(seed, mode, mean, other=None):
        r = report(seed, 100, mean, 20)
        r["rl"]["policy_mode"] = mode
        if other is not None:
            r["rl"]["other_mode"] = {"policy_mode": "deterministic" if mode == "stochastic" else "stochastic",
                                     "mean": other, "std": 0.0, "mean_progress": 20.0}
        return r

    md, data = summarize([run(0, "stochastic", 150, 160), run(1, "stochastic", 130, 170),
                          run(2, "deterministic", 900, 140)])
    assert data["policy_mode"] == "stochastic" and data["groups"][0]["rl"] == [150, 130, 140]
    assert data["groups"][0]["rl_other_mode"] == [160, 170, 900]
    md, data = summarize([run(0, "deterministic", 150), run(1, "deterministic", 130)])  # older: one mode kept
    assert data["policy_mode"] == "deterministic" and "learned policy (deterministic)" in md
    md, data = summarize([run(0, "stochastic", 150, 160), run(1, "stochastic", 130, 170), run(2, "deterministic", 900)])
    assert data["groups"][0]["rl"] == [150, 130]  # the older deterministic-only report is not averaged in
    assert "Evaluated deterministic only (older reports; left out of the rows): r2." in md


def test_lerp_summarize_writes_its_title_and_the_json_beside(tmp_path):
    from lerp.cli import main

    for seed, ret in ((0, 150.0), (1, 50.0)):
        (tmp_path / f"r{seed}").mkdir()
        (tmp_path / f"r{seed}" / "report.json").write_text(json.dumps(report(seed, 100, ret, 20)))
    assert main(["summarize", str(tmp_path / "r0"), str(tmp_path / "r1"), "--out", str(tmp_path / "s.md"),
                 "--title", "Hopper returns"]) == 0
    assert (tmp_path / "s.md").read_text().splitlines()[0] == "# Hopper returns"
    data = json.loads((tmp_path / "s.json").read_text())
    assert data["groups"][0]["rl"] == [150.0, 50.0] and data["groups"][0]["wins"] == 1
