"""SSRR: the sigmoid fit recovers a known curve from noisy samples, the regression learns the curve's
per-step reward, and the method runs end to end."""

import json

import numpy as np
import pytest

from lerp.cli import main
from lerp.data.trajectories import Trajectory
from lerp.rewards.model import RewardModel
from lerp.rewards.ssrr import fit_sigmoid, level_scores, sample_snippets, sigmoid_curve, train_regression


@pytest.mark.parametrize("true", [(0.5, 0.1, 0.8, -12.0), (0.3, -0.2, 1.2, -6.0)])
def test_sigmoid_fit_recovers_a_known_curve(true):
    rng = np.random.default_rng(0)
    eta = np.repeat(np.linspace(0, 0.95, 20), 5)
    score = sigmoid_curve(true, eta) + rng.normal(scale=0.02, size=eta.shape)
    params = fit_sigmoid(eta, score)
    np.testing.assert_allclose(params, true, rtol=0.15, atol=0.03)
    grid = np.linspace(0, 1, 50)
    assert np.abs(sigmoid_curve(params, grid) - sigmoid_curve(true, grid)).max() < 0.03


def test_level_scores_are_rescaled_means():
    trajs = [Trajectory(np.zeros((3, 2), np.float32), np.zeros((2, 1), np.float32), np.zeros(2), eta=e)
             for e in (0.0, 0.0, 0.5, 1.0)]
    levels, y = level_scores(trajs, np.array([4.0, 6.0, 3.0, 1.0]))
    np.testing.assert_allclose(levels, [0.0, 0.5, 1.0])
    np.testing.assert_allclose(y, [1.0, 0.5, 0.0])


def test_snippets_fit_their_rollouts():
    trajs = [Trajectory(np.zeros((n + 1, 2), np.float32), np.zeros((n, 1), np.float32), np.zeros(n), eta=e)
             for n, e in ((30, 0.0), (200, 0.5), (80, 0.9))]
    which, start, length = sample_snippets(trajs, 500, 10, 100, np.random.default_rng(1))
    lens = np.array([len(trajs[w]) for w in which])
    assert (length >= np.minimum(10, lens)).all() and (length < 100).all() and (start + length <= lens).all()
    assert set(which) == {0, 1, 2}


def test_regression_learns_the_curves_reward():
    """Rollouts whose states carry their noise level: the regressed reward's returns follow the curve."""
    rng = np.random.default_rng(0)
    curve = (0.5, 0.0, 1.0, -8.0)
    trajs = []
    for eta in np.linspace(0, 0.9, 10):
        for _ in range(3):
            obs = np.column_stack([np.full(101, eta), rng.normal(size=101)]).astype(np.float32)
            trajs.append(Trajectory(obs, np.zeros((100, 1), np.float32), np.zeros(100), eta=float(eta)))
    model = RewardModel(2, 1, (32, 32), 2, False, np.zeros(2, np.float32), np.ones(2, np.float32))
    train_regression(model, trajs, curve, snippets=400, min_len=10, max_len=60, scale=10.0, l2=1e-4,
                     learning_rate=3e-3, batch_size=32, updates=400, seed=0, show_progress=False)
    pred = np.array([model.predict_return(t) for t in trajs])
    target = np.array([sigmoid_curve(curve, np.array([t.eta]))[0] * 10 for t in trajs])
    assert np.corrcoef(pred, target)[0, 1] > 0.95


def test_ssrr_end_to_end(tmp_path):
    """SSRR's stages in order, PPO on its reward, and its reward reading no entry that ``--ignore-obs`` names."""
    out = tmp_path / "ssrr"
    assert main(["run", "--task", "Hopper-v5", "--method", "ssrr", "--preset", "smoke", "--out", str(out),
                 "--ignore-obs", "2:4"]) == 0
    model = RewardModel.load(out / "ssrr_reward")
    x = np.random.default_rng(0).normal(size=(20, 11)).astype(np.float32)
    y = x.copy()
    y[:, 2:4] += 5.0
    np.testing.assert_array_equal(model.predict(x), model.predict(y))
    y[:, 0] += 5.0
    assert not np.allclose(model.predict(x), model.predict(y))
    report = json.loads((out / "report.json").read_text())
    assert report["method"] == "ssrr" and report["reward"]["pref_acc_entire"] is not None
    assert list(report["timing"]) == ["demonstrator", "demos", "unseen", "bc", "rollouts", "pairs", "airl",
                                      "ssrr_noise", "ssrr_reward", "rl", "eval"]
    fit = json.loads((out / "ssrr_noise" / "sigmoid.json").read_text())
    assert len(fit["levels"]) == 5 and set(fit["params"]) == {"x0", "y0", "c", "k"}
    cfg = json.loads((out / "rl" / "config.json").read_text())
    assert "ssrr_reward" in cfg["inputs"]  # PPO ran on SSRR's reward, not on a preference stage's


def test_ssrr_reuses_a_finished_airl_run(tmp_path, capsys):
    """SSRR's first step is AIRL: its ``airl`` stage reads AIRL's options only, so an AIRL run of the same seed
    gives it (with its PPO budget) to ``--reuse``; an AIRL option set differently does not."""
    airl = tmp_path / "airl"
    assert main(["run", "--task", "Hopper-v5", "--method", "airl", "--preset", "smoke", "--out", str(airl),
                 "--until", "airl"]) == 0
    capsys.readouterr()
    assert main(["run", "--task", "Hopper-v5", "--method", "ssrr", "--preset", "smoke", "--out",
                 str(tmp_path / "ssrr"), "--reuse", str(airl), "--until", "airl"]) == 0
    assert "airl: reused" in capsys.readouterr().out
    assert main(["run", "--task", "Hopper-v5", "--method", "ssrr", "--preset", "smoke", "--out",
                 str(tmp_path / "ssrr-other"), "--reuse", str(airl), "--until", "airl", "--ssrr-updates", "3"]) == 0
    out = capsys.readouterr().out
    assert "pairs: reused" in out and "airl: reused" not in out
