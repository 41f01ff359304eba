"""Behavioural cloning: the loss follows the action space, early stopping keeps the best validation state."""

import numpy as np
import pytest
import torch
from gymnasium import spaces

from lerp import LerpError
from lerp.algorithms.bc import train_bc
from lerp.config import BCConfig
from lerp.data.trajectories import Trajectory

OBS = spaces.Box(-np.inf, np.inf, (3,))


def demos(act_space, episodes=5, length=80, seed=0):
    """Actions are a fixed function of the state: a = clip(W s) (Box) or [s_0 > 0] (Discrete)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(episodes):
        obs = rng.normal(size=(length + 1, 3)).astype(np.float32)
        if isinstance(act_space, spaces.Discrete):
            acts = (obs[:-1, 0] > 0).astype(np.int64)
        else:
            acts = np.clip(obs[:-1] @ np.array([[0.5, -0.2], [0.1, 0.4], [-0.3, 0.2]]), -1, 1).astype(np.float32)
        out.append(Trajectory(obs=obs, acts=acts, rews=np.zeros(length)))
    return out


def test_bc_regresses_continuous_actions():
    act = spaces.Box(-1, 1, (2,))
    policy, info = train_bc(demos(act), BCConfig(hidden=(32,), max_epochs=60, patience=60), OBS, act, seed=0)
    held = demos(act, episodes=2, seed=1)
    x = np.concatenate([t.obs[:-1] for t in held])
    y = np.concatenate([t.acts for t in held])
    pred = policy.act(x, np.random.default_rng(0))
    assert info["loss"] == "mse" and np.mean((pred - y) ** 2) < 0.01
    assert (pred >= -1).all() and (pred <= 1).all()


def test_bc_classifies_discrete_actions():
    act = spaces.Discrete(2)
    policy, info = train_bc(demos(act), BCConfig(hidden=(32,), max_epochs=60, patience=60), OBS, act, seed=0)
    held = demos(act, episodes=2, seed=1)
    x = np.concatenate([t.obs[:-1] for t in held])
    pred = policy.act(x, np.random.default_rng(0))
    assert info["loss"] == "cross-entropy" and pred.dtype == np.int64
    assert (pred == np.concatenate([t.acts for t in held])).mean() > 0.9


def test_early_stopping_returns_the_best_validation_epoch():
    """With a learning rate that overfits, training stops `patience` epochs after the best one, and the
    policy returned has the best epoch's validation loss, not the last one's."""
    act = spaces.Box(-1, 1, (2,))
    few = demos(act, episodes=3, length=30)
    cfg = BCConfig(hidden=(256, 256), learning_rate=3e-2, weight_decay=0.0, max_epochs=200, patience=5,
                   val_fraction=0.34)
    policy, info = train_bc(few, cfg, OBS, act, seed=0)
    losses = [h["val_loss"] for h in info["history"]]
    best = int(np.argmin(losses))
    assert info["epochs"] == best + 1 + cfg.patience < cfg.max_epochs
    assert info["best_val_loss"] == pytest.approx(losses[best])
    rng = np.random.default_rng(0)
    order = rng.permutation(len(few))  # the split train_bc draws first: episode order[0] is held out
    val = few[int(order[0])]
    x = torch.as_tensor((val.obs[:-1] - policy.obs_mean) / policy.obs_std)
    with torch.no_grad():
        mse = float(torch.mean((policy.net(x) - torch.as_tensor(val.acts)) ** 2))
    assert mse == pytest.approx(losses[best], rel=1e-5)
    assert mse < losses[-1]


def test_bc_refuses_a_split_that_leaves_nothing_to_train_on():
    act = spaces.Box(-1, 1, (2,))
    with pytest.raises(LerpError, match="val_fraction"):
        train_bc(demos(act, episodes=1, length=1), BCConfig(val_fraction=0.5), OBS, act, seed=0)


def test_bc_with_sample_draws_actions_at_its_softmax_probabilities_and_keeps_the_rule_when_saved(tmp_path):
    """A demonstrator that acts at random with a state-dependent bias: greedy BC always takes the likelier
    action; with ``sample`` BC reproduces the bias's frequencies (what the Atari presets use: a nearly
    random demonstrator's greedy clone is one fixed action). The rule survives save and load."""
    from lerp.policies import BCPolicy

    act = spaces.Discrete(2)
    rng = np.random.default_rng(0)
    trajs = []
    for _ in range(8):
        obs = rng.normal(size=(301, 3)).astype(np.float32)
        acts = (rng.random(300) < np.where(obs[:-1, 0] > 0, 0.75, 0.25)).astype(np.int64)
        trajs.append(Trajectory(obs=obs, acts=acts, rews=np.zeros(300)))
    cfg = BCConfig(hidden=(16,), max_epochs=40, patience=40, sample=True)
    policy, _ = train_bc(trajs, cfg, OBS, act, seed=0)
    policy.save(tmp_path)
    loaded = BCPolicy.load(tmp_path)
    assert loaded.sample
    x = np.zeros((4000, 3), np.float32)
    x[:2000, 0], x[2000:, 0] = 1.0, -1.0
    a = loaded.act(x, np.random.default_rng(1))
    assert 0.65 < a[:2000].mean() < 0.85 and 0.15 < a[2000:].mean() < 0.35
    np.testing.assert_array_equal(loaded.act(x, np.random.default_rng(1)), a)  # the caller's generator decides
    loaded.sample = False
    greedy = loaded.act(x, np.random.default_rng(1))
    assert greedy[:2000].all() and not greedy[2000:].any()


@pytest.mark.parametrize("kind", ["atari", "mujoco"])
def test_bc_in_bfloat16_gives_autocasts_outputs_bit_for_bit(kind):
    """The rollouts stage runs BC through ``in_precision("bfloat16")`` (weights cast once) instead of autocast
    (weights cast at every call): the logits and the sampled actions must be the same, bit for bit (a CNN's on a
    CPU with native bfloat16, where the rollouts' ``auto`` takes it; elsewhere within bfloat16's rounding)."""
    from lerp.nets import body_for, resolve_precision
    from lerp.policies import BCPolicy, bc_outputs

    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    if kind == "atari":
        obs_space, act_space = spaces.Box(0, 255, (4, 84, 84), np.uint8), spaces.Discrete(6)
        obs = rng.integers(0, 256, size=(12, 4, 84, 84)).astype(np.uint8)
        mean, std, hidden, sample = np.zeros(1, np.float32), np.full(1, 255.0, np.float32), (), True
    else:
        obs_space, act_space = spaces.Box(-np.inf, np.inf, (17,), np.float64), spaces.Box(-1, 1, (6,), np.float32)
        obs = rng.normal(size=(12, 17))
        mean, std = rng.normal(size=17).astype(np.float32), np.full(17, 2.0, np.float32)
        hidden, sample = (64, 64), False
    policy = BCPolicy(body_for(obs_space, 0, hidden, bc_outputs(act_space)), mean, std, obs_space, act_space, hidden,
                      sample=sample)
    fast = policy.in_precision("bfloat16")
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):
        want = policy.logits_or_actions(obs)
    with torch.no_grad():
        got = fast.logits_or_actions(obs)
        full = policy.logits_or_actions(obs)
    assert got.dtype == want.dtype == torch.bfloat16
    if kind == "mujoco" or resolve_precision("auto") == "bfloat16":
        assert torch.equal(got, want)
    else:  # no native bfloat16 (an AVX2 CPU): the channels-last convolution sums in another order
        torch.testing.assert_close(got.float(), want.float(), rtol=2 ** -7, atol=2 ** -7 * float(want.abs().max()))
        assert (got != want).float().mean() < 0.1
    assert not torch.equal(got.float(), full)  # it is bfloat16 arithmetic, not the float32 network
    with torch.autocast("cpu", dtype=torch.bfloat16):
        a = policy.act(obs, np.random.default_rng(1))
    np.testing.assert_array_equal(fast.act(obs, np.random.default_rng(1)), a)
    assert policy.in_precision("float32") is policy
    with pytest.raises(LerpError, match="unknown precision"):
        policy.in_precision("float16")


def test_demonstration_mmd_is_zero_on_the_same_states_and_grows_with_a_shift():
    from lerp.algorithms.bc import DemonstrationMMD, demonstration_mmd

    rng = np.random.default_rng(0)
    demo = rng.normal(size=(800, 5))
    same = demonstration_mmd(demo, demo, np.random.default_rng(1), n=800)
    near = demonstration_mmd(rng.normal(size=(800, 5)), demo, np.random.default_rng(1))
    far = demonstration_mmd(rng.normal(size=(800, 5)) + np.array([2.0, 0, 0, 0, 0]), demo, np.random.default_rng(1))
    half = np.concatenate([rng.normal(size=(400, 5)), rng.normal(size=(400, 5)) + 2.0])
    assert abs(same) < 1e-12
    assert 0 <= near < 0.01 < far
    assert near < demonstration_mmd(half, demo, np.random.default_rng(1)) < far * 2
    # measured in the demonstrations' units: rescaling a feature of both sets changes nothing
    scale = np.array([100.0, 1, 1, 1, 1])
    x = rng.normal(size=(300, 5)) + 0.5
    assert demonstration_mmd(x * scale, demo * scale, np.random.default_rng(2)) == pytest.approx(
        demonstration_mmd(x, demo, np.random.default_rng(2)), rel=1e-6)
    # one reference and one bandwidth for every candidate: the farther a policy's states, the larger the
    # MMD, up to 2 (a bandwidth from the pooled sets would widen with the shift and flatten this)
    mmd = DemonstrationMMD(demo, np.random.default_rng(3))
    base = rng.normal(size=(600, 5))
    shifts = [mmd(base + np.array([d, 0, 0, 0, 0]), np.random.default_rng(4)) for d in (0.0, 1.0, 3.0, 10.0, 100.0)]
    assert all(a < b for a, b in zip(shifts, shifts[1:], strict=False)) and shifts[-1] <= 2.0
    with pytest.raises(LerpError, match="shape"):
        mmd(rng.normal(size=(10, 4)), np.random.default_rng(0))
    with pytest.raises(LerpError):
        demonstration_mmd(np.zeros((0, 5)), demo, rng)
