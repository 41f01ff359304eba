"""A reward trained on a small synthetic problem ranks held-out pairs; training is deterministic."""

import numpy as np
import pytest
import torch
from gymnasium import spaces

from lerp import LerpError, RewardModel, make_pairs
from lerp.config import RewardConfig
from lerp.data.pairs import PairSet
from lerp.data.trajectories import Trajectory
from lerp.rewards.training import SnippetIndex, pair_accuracy, train_reward

OBS, ACT = spaces.Box(-np.inf, np.inf, (4,)), spaces.Box(-1, 1, (2,))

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


def data(flip_member=None):
    """Training rollouts, 300 training pairs per member (two members) and 100 validation pairs."""
    levels = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
    train = synthetic(4, levels, seed=1)
    rng = np.random.default_rng(0)
    pairs = [make_pairs(train, 300, 20, rng, member=m) for m in range(2)]
    if flip_member is not None:  # this member's pairs say the opposite
        p = pairs[flip_member]
        pairs[flip_member] = PairSet(p.worse, p.better, p.start_worse, p.start_better, p.length_worse,
                                     p.length_better, p.eta_better, p.eta_worse, p.member, p.stride)
    return train, PairSet.concat(pairs), make_pairs(train, 100, 20, rng)


def fit(objective="lerp", seed=0, flip_member=None, **cfg_kw):
    train, tr, val = data(flip_member)
    cfg = RewardConfig(**{**CFG.__dict__, "objective": objective, **cfg_kw})
    return train_reward(train, tr, val, cfg, OBS, ACT, seed=seed, show_progress=False)


@pytest.mark.parametrize("objective,hidden", [("drex", (32, 32)), ("lerp", (32, 32)), ("lerp-l", (32, 32)),
                                             ("less", (32, 32)), ("lerp", ())])
def test_trained_reward_ranks_heldout_pairs(objective, hidden):
    """Every objective, and LERP with a linear reward (no hidden layer, a lever of results/levers.md)."""
    model, info = fit(objective, hidden=hidden)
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
    # everything the rl stage reads after loading: the clamp, the output statistics, the meta (its precision)
    for (k, va), (k2, vb) in zip(a.state_dict().items(), loaded.state_dict().items(), strict=True):
        assert k == k2 and torch.equal(va, vb), k
    assert loaded.meta == a.meta and torch.isfinite(loaded.in_lo).all() and (loaded.in_hi > loaded.in_lo).all()
    far = np.full((2, 4), 100.0, np.float32)  # beyond the training states: the clamp acts
    np.testing.assert_allclose(RewardModel.load(tmp_path / "model.json").predict(far), a.predict(far), rtol=1e-6)
    assert np.allclose(a.predict(far), a.predict(np.full((2, 4), 1e4, np.float32)))


def test_a_linear_term_adds_w_dot_z_to_each_member_and_survives_save_load(tmp_path):
    """reward.linear_term: member(z) = mlp(z) + w . z on the standardised, clamped input; trained, saved, reloaded."""
    model, _ = fit(seed=2, linear_term=True)
    obs = np.random.default_rng(1).normal(scale=2, size=(6, 4)).astype(np.float32)
    z = torch.clamp((torch.as_tensor(obs) - model.in_mean) / model.in_std, model.in_lo, model.in_hi)
    member = model.members[1]
    with torch.no_grad():
        expected = (member.mlp(z) + z @ member.linear.weight.T).squeeze(-1).numpy()
    assert np.abs(member.linear.weight.detach().numpy()).max() > 0.01  # the term is trained, not left at 0
    np.testing.assert_allclose(model.predict_members(obs)[1], expected, rtol=1e-5, atol=1e-6)
    model.save(tmp_path)
    loaded = RewardModel.load(tmp_path)
    assert loaded.linear_term
    np.testing.assert_allclose(loaded.predict_members(obs), model.predict_members(obs), rtol=1e-6)
    held = synthetic(3, [0.0, 0.2, 0.4, 0.6, 0.8, 1.0], seed=99)
    assert np.corrcoef([model.predict_return(t) for t in held], [t.ret for t in held])[0, 1] > 0.8


def test_a_linear_term_on_image_stacks_is_refused_up_front():
    from lerp import resolve

    with pytest.raises(LerpError, match="linear_term is for vector observations"):
        resolve("ALE/Pong-v5", "smoke", overrides={"reward": {"linear_term": True}})


def test_predict_on_known_weights():
    """One linear member r(s) = w . z + b on standardised inputs z = (s - mean) / std, clamped to [lo, hi]."""
    model = RewardModel(2, 1, hidden=(), ensemble=2, in_mean=np.array([1.0, -1.0]), in_std=np.array([2.0, 0.5]))
    with torch.no_grad():
        model.members[0][0].weight.copy_(torch.tensor([[1.0, 2.0]]))
        model.members[0][0].bias.fill_(0.5)
        model.members[1][0].weight.copy_(torch.tensor([[-1.0, 0.0]]))
        model.members[1][0].bias.fill_(0.0)
    obs = np.array([[3.0, 0.0], [1.0, -1.0]], np.float32)  # z = (1, 2) and (0, 0)
    np.testing.assert_allclose(model.predict_members(obs), [[5.5, 0.5], [-1.0, 0.0]], rtol=1e-6)
    np.testing.assert_allclose(model.predict(obs), [2.25, 0.25], rtol=1e-6)
    model.in_lo.copy_(torch.tensor([-1.0, -1.0]))
    model.in_hi.copy_(torch.tensor([1.0, 1.0]))  # z = (1, 2) is clamped to (1, 1)
    np.testing.assert_allclose(model.predict_members(obs)[:, 0], [3.5, -1.0], rtol=1e-6)


def test_each_member_trains_on_its_own_pairs():
    """Member 1's pairs are reversed: it learns the opposite reward while member 0 learns the true one."""
    model, info = fit("drex", flip_member=1)
    held = synthetic(3, [0.0, 0.2, 0.4, 0.6, 0.8, 1.0], seed=99)
    true = [t.ret for t in held]
    per_member = np.array([model.predict_members(t.obs[1:]).sum(1) for t in held])  # [N, 2]
    assert np.corrcoef(per_member[:, 0], true)[0, 1] > 0.8
    assert np.corrcoef(per_member[:, 1], true)[0, 1] < -0.8
    assert [m["pairs"] for m in info["members"]] == [300, 300]


def test_early_stopping_restores_the_best_validation_state():
    """The model returned is each member's best validation state, not its last one."""
    train, tr, val = data()
    cfg = RewardConfig(**{**CFG.__dict__, "learning_rate": 3e-2, "max_updates": 600, "eval_every": 10,
                          "patience": 4})
    model, info = train_reward(train, tr, val, cfg, OBS, ACT, seed=0, show_progress=False)
    index = SnippetIndex(train, False)
    stopped_after_best = 0
    for m, summary in enumerate(info["members"]):
        acc = pair_accuracy(model, index, val, member=m).mean()
        assert acc == pytest.approx(summary["best_val_acc"])
        evals = [h for h in info["history"] if h["member"] == m]
        assert summary["best_val_acc"] == max(h["val_acc"] for h in evals)
        stopped_after_best += summary["updates"] > summary["best_update"]
        if summary["updates"] > summary["best_update"]:  # the last state seen is not the one returned
            assert summary["updates"] == summary["best_update"] + cfg.patience * cfg.eval_every
    assert stopped_after_best >= 1


def test_clip_inputs_bounds_are_the_training_range():
    model, _ = fit(clip_inputs=True)
    train = synthetic(4, [0.0, 0.2, 0.4, 0.6, 0.8, 1.0], seed=1)
    z = (np.concatenate([t.obs[1:] for t in train]) - model.in_mean.numpy()) / model.in_std.numpy()
    np.testing.assert_allclose(model.in_lo.numpy(), z.min(0), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(model.in_hi.numpy(), z.max(0), rtol=1e-5, atol=1e-5)
    far = np.array([[100.0, -100.0, 100.0, 100.0]], np.float32)
    edge = np.clip(far, model.in_lo.numpy() * model.in_std.numpy() + model.in_mean.numpy(),
                   model.in_hi.numpy() * model.in_std.numpy() + model.in_mean.numpy())
    np.testing.assert_allclose(model.predict(far), model.predict(edge), rtol=1e-5)
    free, _ = fit(clip_inputs=False)
    assert np.isinf(free.in_hi.numpy()).all()


@pytest.mark.parametrize("clip_inputs", [True, False])
def test_ignored_observation_entries_never_move_the_reward(tmp_path, clip_inputs):
    """``reward.ignore_obs``: entries 1 and 3 held at 0 inside the model, in training, after a save and load,
    and in RL's frozen copy; the entries it reads still move it."""
    from lerp.rewards.model import FrozenEnsemble

    model, _ = fit(clip_inputs=clip_inputs, ignore_obs="1:2,3")
    model.save(tmp_path)
    loaded = RewardModel.load(tmp_path)
    rng = np.random.default_rng(0)
    x = rng.normal(size=(50, 4)).astype(np.float32)
    y = x.copy()
    y[:, [1, 3]] = rng.normal(scale=10.0, size=(50, 2))
    for m in (model, loaded):
        np.testing.assert_array_equal(m.predict(x), m.predict(y))
        np.testing.assert_allclose(FrozenEnsemble(m)(y), m.predict_members(x), rtol=1e-5, atol=1e-5)
    z = x.copy()
    z[:, 0] += 1.0
    assert not np.allclose(loaded.predict(x), loaded.predict(z))
    plain, _ = fit(clip_inputs=clip_inputs)
    assert not np.allclose(plain.predict(x), plain.predict(y))


@pytest.mark.parametrize("spec,message", [("4:6", "within"), ("2:2", "non-empty"), ("a:b", "start:stop"),
                                          ("0:4", "no observation entry")])
def test_ignored_observation_ranges_are_checked(spec, message):
    from lerp.config import ignored_obs

    with pytest.raises(LerpError, match=message):
        ignored_obs(spec, 4)
    assert ignored_obs("27:30, 1", 105) == [1, 27, 28, 29]


def test_load_rejects_foreign_files(tmp_path):
    (tmp_path / "model.json").write_text('{"kind": "bc"}')
    (tmp_path / "model.safetensors").write_bytes(b"garbage")
    with pytest.raises(LerpError, match="not a 'reward'"):
        RewardModel.load(tmp_path)
    (tmp_path / "model.json").write_text('{"kind": "reward", "obs_dim": 4}')
    with pytest.raises(LerpError, match="safetensors"):
        RewardModel.load(tmp_path)


@pytest.mark.parametrize("hidden,linear_term", [((32, 32), False), ((), False), ((32, 32), True)])
def test_frozen_ensemble_matches_the_model(hidden, linear_term):
    from lerp.rewards.model import FrozenEnsemble

    model, _ = fit(seed=1, hidden=hidden, linear_term=linear_term)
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


def test_validation_loss_is_the_objectives_own():
    """The early-stopping tie-break reads the objective's loss on validation pairs, not D-REX's."""
    from lerp.rewards.objectives import preference_loss

    train, tr, val = data()
    cfg = RewardConfig(**{**CFG.__dict__, "objective": "lerp", "max_updates": 100, "eval_every": 100})
    model, info = train_reward(train, tr, val, cfg, OBS, ACT, seed=0, show_progress=False)
    index = SnippetIndex(train, False)
    from lerp.rewards.training import snippet_returns

    with torch.no_grad():
        ret = snippet_returns(model, 0, index, val, np.arange(len(val))).double().numpy()
    lerp_loss = preference_loss(ret[:, 0], ret[:, 1], val.eta_better, val.eta_worse, "lerp").mean()
    drex_loss = preference_loss(ret[:, 0], ret[:, 1], val.eta_better, val.eta_worse, "drex").mean()
    recorded = next(h["val_loss"] for h in info["history"] if h["member"] == 0)
    assert recorded == pytest.approx(lerp_loss, rel=1e-4) and abs(lerp_loss - drex_loss) > 1e-3


def test_bfloat16_training_ranks_as_well_and_is_not_float32():
    """reward.precision=bfloat16 really changes the arithmetic (other weights than float32's) and the reward
    still ranks held-out pairs and correlates with the truth."""
    held = synthetic(3, [0.0, 0.2, 0.4, 0.6, 0.8, 1.0], seed=99)
    test = make_pairs(held, 300, 20, np.random.default_rng(5))
    full, info32 = fit("lerp", precision="float32")
    half, info = fit("lerp", precision="bfloat16")
    assert (info32["precision"], info["precision"]) == ("float32", "bfloat16")
    assert not torch.equal(full.members[0][0].weight, half.members[0][0].weight)
    for model in (full, half):
        assert pair_accuracy(model, SnippetIndex(held, False), test).mean() > 0.8
        assert np.corrcoef([model.predict_return(t) for t in held], [t.ret for t in held])[0, 1] > 0.8
    assert info["members"][0]["best_val_acc"] > 0.8


def test_unknown_precision_is_refused():
    from lerp.config import resolve

    with pytest.raises(LerpError, match="precision"):
        resolve("HalfCheetah-v5", "smoke", overrides={"reward": {"precision": "float16"}})


def test_auto_precision_is_bfloat16_only_where_the_cpu_does_it_natively(monkeypatch):
    from lerp.rewards import training

    assert training.resolve_precision("float32") == "float32"
    assert training.resolve_precision("bfloat16") == "bfloat16"
    monkeypatch.setattr(torch.ops.mkldnn, "_is_mkldnn_bf16_supported", lambda: False)
    assert training.resolve_precision("auto") == "float32"
    monkeypatch.setattr(torch.ops.mkldnn, "_is_mkldnn_bf16_supported", lambda: True)
    assert training.resolve_precision("auto") == ("bfloat16" if torch.backends.mkldnn.is_available() else "float32")


@pytest.mark.parametrize("space", ["discrete", "box"])
def test_a_state_action_reward_reads_the_same_features_in_training_prediction_and_rl(space):
    """``reward.use_actions``: the inputs the trainer builds (``reward_inputs``), ``predict(obs, acts)`` and the
    reward PPO gets (``LearnedReward``) agree, for one-hot discrete actions (given as integers or one-hot) and
    for continuous ones."""
    from lerp.rewards.normalizers import LearnedReward
    from lerp.rewards.training import reward_inputs

    rng = np.random.default_rng(0)
    act_space = spaces.Discrete(3) if space == "discrete" else spaces.Box(-1.0, 1.0, (2,), np.float32)
    discrete = space == "discrete"
    act_dim = 3 if discrete else 2
    torch.manual_seed(0)
    model = RewardModel(4, act_dim, (8,), 2, use_actions=True, in_mean=rng.normal(size=4 + act_dim),
                        in_std=rng.uniform(0.5, 2.0, size=4 + act_dim), discrete_actions=discrete)
    acts = rng.integers(0, 3, size=12) if discrete else rng.uniform(-1, 1, size=(12, 2)).astype(np.float32)
    traj = Trajectory(obs=rng.normal(size=(13, 4)).astype(np.float32), acts=acts, rews=np.zeros(12))
    with torch.no_grad():
        trained_on = model(torch.as_tensor(reward_inputs(traj, True, act_space))).numpy().mean(0)
    predicted = model.predict(traj.obs[1:], acts)
    in_rl = LearnedReward(model, "none", act_space=act_space)(traj.obs[1:], acts, learning=False)
    np.testing.assert_allclose(predicted, trained_on, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(in_rl, trained_on, rtol=1e-5, atol=1e-6)
    if discrete:
        np.testing.assert_allclose(model.predict(traj.obs[1:], np.eye(3, dtype=np.float32)[acts]), predicted)
        assert not np.allclose(model.predict(traj.obs[1:], (acts + 1) % 3), predicted)  # the action matters
