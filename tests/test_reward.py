"""A reward trained on a small synthetic problem ranks held-out pairs; training is deterministic."""

import numpy as np
import pytest
import torch

from lerp import LerpError, RewardModel, make_pairs
from lerp.config import RewardConfig
from lerp.preferences import PairSet
from lerp.reward import SnippetIndex, pair_accuracy, train_reward
from lerp.trajectories import Trajectory

W = np.array([1.0, -0.5, 0.0, 0.25])


def synthetic(n_per_level, levels, seed, length=60):
    """States drift along W less the more noise: the true per-step reward is W . s."""
    rng = np.random.default_rng(seed)
    out = []
    for eta in levels:
        for _ in range(n_per_level):
            drift = (1.0 - eta) * W / np.linalg.norm(W)
            obs = rng.normal(scale=1.0, size=(length + 1, 4)) + drift * 2.0
            out.append(Trajectory(obs=obs.astype(np.float32), acts=np.zeros((length, 2), np.float32),
                                  rews=obs[1:] @ W, eta=eta))
    return out


CFG = RewardConfig(objective="lerp", ensemble=2, hidden=(32, 32), learning_rate=3e-3, weight_decay=1e-4,
                   batch_size=32, max_updates=300, eval_every=50, patience=3)


def fit(objective="lerp", seed=0):
    levels = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
    train = synthetic(4, levels, seed=1)
    rng = np.random.default_rng(0)
    pairs = [make_pairs(train, 300, 20, rng, member=m) for m in range(2)]
    tr = PairSet.concat(pairs)
    val = make_pairs(train, 100, 20, rng)
    cfg = RewardConfig(**{**CFG.__dict__, "objective": objective})
    return train_reward(train, tr, val, cfg, obs_dim=4, act_dim=2, seed=seed, show_progress=False)


@pytest.mark.parametrize("objective", ["drex", "lerp", "lerp-l"])
def test_trained_reward_ranks_heldout_pairs(objective):
    model, info = fit(objective)
    held = synthetic(3, [0.0, 0.2, 0.4, 0.6, 0.8, 1.0], seed=99)
    test = make_pairs(held, 300, 20, np.random.default_rng(5))
    acc = pair_accuracy(model, SnippetIndex(held, False), test).mean()
    assert acc > 0.8, f"{objective}: held-out preference accuracy {acc:.2f}"
    pred = [model.predict_return(t) for t in held]
    assert np.corrcoef(pred, [t.ret for t in held])[0, 1] > 0.8
    assert len(info["members"]) == 2


def test_same_seed_same_model_and_save_load(tmp_path):
    a, _ = fit(seed=3)
    b, _ = fit(seed=3)
    for (k, va), vb in zip(a.state_dict().items(), b.state_dict().values(), strict=True):
        assert torch.equal(va, vb), k
    c, _ = fit(seed=4)
    assert not torch.equal(a.members[0][0].weight, c.members[0][0].weight)
    a.save(tmp_path)
    loaded = RewardModel.load(tmp_path)
    obs = np.random.default_rng(0).normal(size=(7, 4)).astype(np.float32)
    out = loaded.predict(obs)
    assert out.shape == (7,)
    np.testing.assert_allclose(out, a.predict(obs), rtol=1e-6)
    np.testing.assert_allclose(out, a.predict_members(obs).mean(0), rtol=1e-6)
    with pytest.raises(LerpError, match=r"shape \[T, 4\]"):
        loaded.predict(obs[:, :3])


def test_load_rejects_foreign_files(tmp_path):
    (tmp_path / "model.json").write_text('{"kind": "bc"}')
    (tmp_path / "model.safetensors").write_bytes(b"garbage")
    with pytest.raises(LerpError, match="not a 'reward'"):
        RewardModel.load(tmp_path)
    (tmp_path / "model.json").write_text('{"kind": "reward", "obs_dim": 4}')
    with pytest.raises(LerpError, match="safetensors"):
        RewardModel.load(tmp_path)


def test_frozen_ensemble_matches_the_model():
    from lerp.reward import FrozenEnsemble

    model, _ = fit(seed=1)
    model.in_lo.fill_(-1.5)  # exercise input clipping too
    model.in_hi.fill_(1.5)
    obs = np.random.default_rng(0).normal(scale=3, size=(9, 4)).astype(np.float32)
    np.testing.assert_allclose(FrozenEnsemble(model)(obs), model.predict_members(obs), rtol=1e-5, atol=1e-6)


def test_output_statistics_for_rl_normalisation():
    """out_mean/out_std are each member's output statistics on the training transitions; out_floor its
    mean on the noisiest level's transitions, which a reward that ranks noise correctly puts lowest."""
    model, _ = fit()
    train = synthetic(4, [0.0, 0.2, 0.4, 0.6, 0.8, 1.0], seed=1)
    everything = model.predict_members(np.concatenate([t.obs[1:] for t in train]))
    noisiest = model.predict_members(np.concatenate([t.obs[1:] for t in train if t.eta == 1.0]))
    np.testing.assert_allclose(model.out_mean.numpy(), everything.mean(1), rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(model.out_floor.numpy(), noisiest.mean(1), rtol=1e-4, atol=1e-5)
    assert (model.out_floor < model.out_mean).all()
