"""The learned reward replaces the ground truth in RL: the learner never sees it, but it is logged.
Also: the RL-time normalisers, the demonstrator's checkpoint freezing, PPO policies saved and loaded."""

import contextlib
import json

import numpy as np
import pytest
import torch
from stable_baselines3.common.callbacks import BaseCallback

from lerp import RewardModel
from lerp.algorithms.ppo import Checkpoints, make_venv, train_ppo
from lerp.config import PPOConfig
from lerp.envs import task_spaces
from lerp.policies import PPOPolicy
from lerp.rewards.normalizers import NORMALIZERS, get_normalizer
from lerp.rewards.vecenv import RewardVecEnv

TASK = "Hopper-v5"
SMALL = PPOConfig(n_envs=2, n_steps=64, batch_size=64, n_epochs=1)


def model_for(task: str) -> RewardModel:
    obs_space, act_space = task_spaces(task)
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    d = obs_space.shape[0]
    model = RewardModel(d, act_space.shape[0], (16, 16), 2, False, rng.normal(size=d), rng.uniform(0.5, 2.0, size=d))
    model.out_mean.copy_(torch.tensor([0.7, -0.1]))
    model.out_std.copy_(torch.tensor([2.0, 0.5]))
    model.out_floor.copy_(torch.tensor([0.3, -0.2]))
    return model


@pytest.mark.parametrize("norm", ["scale", "floor"])
def test_learned_reward_replaces_truth_and_uses_the_terminal_state(norm):
    """Reward = mean over members of (member(s_{t+1}) - floor) / out_std - c |a|^2 (floor = 0 for
    ``scale``); at a fall s_{t+1} is the true last state (not the reset one), and the true reward only
    reaches ``info``."""
    model = model_for(TASK)
    venv = make_venv(TASK, PPOConfig(n_envs=2), seed=0, model=model, reward_norm=norm, ctrl_cost=0.5)
    wrapper = venv.venv
    assert isinstance(wrapper, RewardVecEnv)
    wrapper.reset()
    rng = np.random.default_rng(0)
    saw_done = False
    for _ in range(300):
        acts = rng.uniform(-1, 1, size=(2, 3)).astype(np.float32)
        wrapper.step_async(acts)
        obs, rews, dones, infos = wrapper.step_wait()
        nxt = np.stack([infos[i]["terminal_observation"] if d else obs[i] for i, d in enumerate(dones)])
        floor = np.array([[0.3], [-0.2]]) if norm == "floor" else 0.0
        members = (model.predict_members(nxt) - floor) / np.array([[2.0], [0.5]])
        expected = members.mean(0) - 0.5 * np.sum(acts ** 2, axis=1)
        np.testing.assert_allclose(rews, expected, rtol=1e-4, atol=1e-5)
        assert all("true_reward" in info for info in infos)
        saw_done |= bool(dones.any())
    assert saw_done, "random actions should make Hopper fall within 300 steps"


def test_normalisers_on_known_outputs():
    model = model_for(TASK)
    members = np.array([[1.0, 3.0], [0.4, -0.1]], np.float32)
    std, mean, floor = np.array([[2.0], [0.5]]), np.array([[0.7], [-0.1]]), np.array([[0.3], [-0.2]])
    expected = {"scale": members / std, "fixed": (members - mean) / std, "floor": (members - floor) / std,
                "sigmoid": 1 / (1 + np.exp(-members)),
                "sigmoid-fixed": 1 / (1 + np.exp(-(members - mean) / std)), "none": members,
                "running": (members - mean) / std,
                "softplus": np.log1p(np.exp(members))}
    assert set(expected) == set(NORMALIZERS)
    for name, want in expected.items():
        np.testing.assert_allclose(get_normalizer(name, model)(members, False), want, rtol=1e-5, atol=1e-6,
                                   err_msg=name)
    np.testing.assert_allclose(get_normalizer("scale", model, clip=1.0)(members, False), np.clip(members / std, -1, 1))
    running = get_normalizer("running", model)
    batches = [np.random.default_rng(k).normal(3.0, 2.0, size=(2, 500)) for k in range(4)]
    for b in batches:
        out = running(b, True)
    seen = np.concatenate(batches, axis=1)
    np.testing.assert_allclose(out, (b - seen.mean(1, keepdims=True)) / seen.std(1, keepdims=True), rtol=1e-2,
                               atol=1e-2)


class RecordRewards(BaseCallback):
    """What PPO's rollout buffer received, against what the wrapper handed out and the truth."""

    def __init__(self) -> None:
        super().__init__()
        self.given, self.truth, self.buffers = [], [], []

    def _on_step(self) -> bool:
        self.given.append(np.array(self.locals["rewards"]))
        self.truth.append(np.array([info["true_reward"] for info in self.locals["infos"]]))
        return True

    def _on_rollout_end(self) -> None:
        self.buffers.append(self.model.rollout_buffer.rewards.copy())


def test_ppo_learns_from_the_learned_reward_only(tmp_path):
    """The rewards in PPO's rollout buffer, through ``train_ppo`` as the rl stage calls it, are those of the
    learned formula on the transitions it made (members minus their floor, over their std, averaged, minus the
    control penalty), never the true ones."""
    cfg = PPOConfig(n_envs=2, n_steps=64, batch_size=64, n_epochs=1, norm_reward=False)
    model = model_for(TASK)
    cb = RecordRewards()
    _, venv, _ = train_ppo(TASK, cfg, 128, seed=0, out=tmp_path, model=model, reward_norm="floor", ctrl_cost=0.5,
                           record=True, extra_callbacks=[cb])
    buffer = np.concatenate(cb.buffers)  # [steps, envs]
    recorded = venv.venv.recorded
    assert len(recorded) == len(buffer) == 128 // cfg.n_envs
    expected = []
    for _, acts, nxt, _ in recorded:
        members = (model.predict_members(nxt) - np.array([[0.3], [-0.2]])) / np.array([[2.0], [0.5]])
        expected.append(members.mean(0) - 0.5 * np.sum(acts.astype(np.float64) ** 2, axis=1))
    np.testing.assert_allclose(buffer, np.stack(expected), rtol=1e-4, atol=1e-5)  # no truncation in 64 steps
    np.testing.assert_allclose(buffer, np.stack(cb.given), rtol=1e-5, atol=1e-6)
    assert np.abs(buffer - np.stack(cb.truth)).min() > 1e-6


def test_episode_record_carries_learned_and_true_return():
    model = model_for(TASK)
    wrapper = RewardVecEnv(make_venv(TASK, PPOConfig(n_envs=1), seed=0).venv.venv, model)
    wrapper.reset()
    learned = true = 0.0
    rng = np.random.default_rng(1)
    for _ in range(1000):
        wrapper.step_async(rng.uniform(-1, 1, size=(1, 3)).astype(np.float32))
        _, rews, dones, infos = wrapper.step_wait()
        learned += float(rews[0])
        true += infos[0]["true_reward"]
        if dones[0]:
            ep = infos[0]["episode"]
            assert np.isclose(ep["r"], learned, rtol=1e-5) and np.isclose(ep["true_r"], true)
            assert ep["l"] > 0 and np.isfinite(ep["progress"])
            return
    raise AssertionError("no episode ended")


@pytest.mark.parametrize("target,expect_first", [(0.0, True), (1e9, False)])
def test_checkpoints_freeze_at_the_first_checkpoint_reaching_the_target(tmp_path, target, expect_first):
    ckpt = Checkpoints(tmp_path / "ck", "CartPole-v1", seed=0, every=256, max_steps=1024, unseen_steps=256,
                       target=target, deterministic=True, net_arch=(64, 64), episodes=1)
    train_ppo("CartPole-v1", SMALL, 4096, seed=0, out=tmp_path, extra_callbacks=[ckpt])
    steps = [c["timesteps"] for c in ckpt.saved]
    if expect_first:  # every return is >= 0: frozen at the first checkpoint, then 256 more steps
        assert ckpt.frozen_at == steps[0] == 256
    else:  # never reached: frozen at the step budget
        assert ckpt.frozen_at == 1024
    assert steps[-1] == ckpt.frozen_at + 256 and ckpt.model.num_timesteps < 4096
    assert all((tmp_path / "ck" / f"step_{s:09d}" / "policy.safetensors").exists() for s in steps)


@pytest.mark.parametrize("confirm", [0, 16])
def test_a_checkpoint_that_reaches_the_target_by_luck_freezes_only_unconfirmed(tmp_path, monkeypatch, confirm):
    """With ``confirm_episodes``, a checkpoint whose first score reaches the target is scored over more episodes
    (other starts), and freezes only if its mean over all of them still reaches it. The scores are scripted: the
    first 8 episodes of every checkpoint score 300, the confirmation's 100 until the third checkpoint."""
    from types import SimpleNamespace

    import lerp.algorithms.ppo as ppo_module

    calls: list[tuple[int, int]] = []

    def scripted(task, policy, episodes, seed, max_steps):
        calls.append((episodes, seed))
        good = seed == 555_000 or sum(s == 555_000 for _, s in calls) >= 3
        return [SimpleNamespace(ret=300.0 if good else 100.0, progress=1.0)] * episodes

    monkeypatch.setattr(ppo_module, "collect", scripted)
    ckpt = Checkpoints(tmp_path / "ck", "CartPole-v1", seed=0, every=256, max_steps=2048, unseen_steps=0,
                       target=250.0, deterministic=True, net_arch=(64, 64), episodes=8, confirm_episodes=confirm)
    train_ppo("CartPole-v1", SMALL, 2048, seed=0, out=tmp_path, extra_callbacks=[ckpt])
    assert ckpt.reached_target and ckpt.model.num_timesteps < 2048
    if not confirm:  # the first score decides: frozen at the first checkpoint
        assert ckpt.frozen_at == 256 and all("confirm_return" not in c for c in ckpt.saved)
        return
    assert ckpt.frozen_at == 768 and [c["timesteps"] for c in ckpt.saved] == [256, 512, 768]
    assert [c["confirm_return"] for c in ckpt.saved] == [100.0, 100.0, 300.0]
    assert ckpt.saved[0]["confirmed_return"] == pytest.approx((8 * 300 + 16 * 100) / 24)
    assert (16, 777_000) in calls


@pytest.mark.parametrize("task", ["Hopper-v5", "CartPole-v1"])
def test_ppo_policy_save_load_acts_the_same(tmp_path, task):
    ppo, venv, _ = train_ppo(task, SMALL, 128, seed=0, out=tmp_path)
    PPOPolicy.save_from(tmp_path / "p", ppo, venv, (64, 64))
    from lerp.algorithms.ppo import current_policy

    live = current_policy(ppo, venv, deterministic=False)
    loaded = PPOPolicy.load(tmp_path / "p", deterministic=False)
    obs = np.stack([venv.venv.venv.envs[0].observation_space.sample() for _ in range(16)]).astype(np.float32)
    obs = np.clip(obs, -5, 5)
    a = live.act(obs, np.random.default_rng(3))
    b = loaded.act(obs, np.random.default_rng(3))
    np.testing.assert_allclose(a, b, rtol=1e-6)
    np.testing.assert_allclose(live.with_mode(True).act(obs, np.random.default_rng(0)),
                               loaded.with_mode(True).act(obs, np.random.default_rng(0)), rtol=1e-6)
    assert b.shape[0] == 16 and (b.dtype == np.int64) == (task == "CartPole-v1")


def _act_through_distribution(policy: PPOPolicy, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """What ``PPOPolicy.act`` computed before its direct forward: SB3's distribution object."""
    x = torch.as_tensor(policy.normalize(obs), dtype=torch.float32)
    with torch.no_grad():
        dist = policy.policy.get_distribution(x).distribution
    space = policy.act_space
    if hasattr(dist, "probs") and not hasattr(dist, "loc"):
        probs = dist.probs.numpy()
        idx = probs.argmax(1) if policy.deterministic else (rng.random((len(probs), 1)) < probs.cumsum(1)).argmax(1)
        return (idx + space.start).astype(np.int64)
    mean, std = dist.mean.numpy(), dist.stddev.numpy()
    acts = mean if policy.deterministic else mean + std * rng.standard_normal(mean.shape)
    return np.clip(acts, space.low, space.high).astype(np.float32)


@pytest.mark.parametrize("task", ["Hopper-v5", "CartPole-v1"])
def test_direct_actor_forward_equals_sb3_distribution(tmp_path, task):
    ppo, venv, _ = train_ppo(task, SMALL, 128, seed=0, out=tmp_path)
    from lerp.algorithms.ppo import current_policy

    obs = np.clip(np.stack([venv.venv.venv.envs[0].observation_space.sample() for _ in range(32)]), -5, 5)
    for deterministic in (False, True):
        policy = current_policy(ppo, venv, deterministic)
        np.testing.assert_array_equal(policy.act(obs.astype(np.float32), np.random.default_rng(4)),
                                      _act_through_distribution(policy, obs.astype(np.float32),
                                                                np.random.default_rng(4)))


def test_distribution_checks_do_not_change_ppo(tmp_path):
    """PPO trains with torch.distributions' argument checks off (for speed): the same weights as with them,
    and the global setting is restored afterwards."""
    from torch.distributions import Distribution

    from lerp.algorithms import ppo as ppo_mod

    before = Distribution._validate_args
    fast, _, _ = train_ppo("Hopper-v5", SMALL, 256, seed=3, out=tmp_path / "a")
    assert Distribution._validate_args == before
    original = ppo_mod.no_distribution_checks
    try:
        ppo_mod.no_distribution_checks = contextlib.nullcontext  # type: ignore[assignment]
        checked, _, _ = train_ppo("Hopper-v5", SMALL, 256, seed=3, out=tmp_path / "b")
    finally:
        ppo_mod.no_distribution_checks = original
    for a, b in zip(fast.policy.parameters(), checked.policy.parameters(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)


def test_bfloat16_updates_run_the_cnn_under_autocast_and_the_heads_in_float32(tmp_path, monkeypatch):
    """``ppo.precision=bfloat16`` on frames: in the gradient steps the Nature CNN (its convolutions and its linear
    layer) runs inside CPU bfloat16 autocast, the policy and value heads outside it; the weights stay float32 and
    one update lands near float32's; float32 never enters autocast. On vector observations ``auto`` is float32
    and ``bfloat16`` is refused (there is no CNN)."""
    import dataclasses

    pytest.importorskip("ale_py")
    pytest.importorskip("cv2")
    from lerp.algorithms.ppo import AutocastPPO, ppo_precision
    from lerp.errors import LerpError

    seen: list[tuple[str, int, bool]] = []  # (layer kind, output width, under autocast) in the gradient steps

    def autocast_on() -> bool:
        return (torch.is_autocast_cpu_enabled() if hasattr(torch, "is_autocast_cpu_enabled")
                else torch.is_autocast_enabled("cpu"))

    linear, conv2d = torch.nn.functional.linear, torch.nn.functional.conv2d

    def spy_linear(x, weight, bias=None):  # type: ignore[no-untyped-def]
        if torch.is_grad_enabled():  # the gradient steps (rollouts run without autograd)
            seen.append(("linear", weight.shape[0], autocast_on()))
        return linear(x, weight, bias)

    def spy_conv(x, weight, *args, **kwargs):  # type: ignore[no-untyped-def]
        if torch.is_grad_enabled():
            seen.append(("conv", weight.shape[0], autocast_on()))
        return conv2d(x, weight, *args, **kwargs)

    monkeypatch.setattr(torch.nn.functional, "linear", spy_linear)
    monkeypatch.setattr(torch.nn.functional, "conv2d", spy_conv)
    cfg = PPOConfig(n_envs=2, n_steps=32, batch_size=32, n_epochs=1, net_arch=(), norm_obs=False, ent_coef=0.01)
    fp32, _, _ = train_ppo("ALE/Pong-v5", cfg, 64, seed=3, out=tmp_path / "a", max_steps=50)
    assert seen and not any(on for _, _, on in seen) and type(fp32) is not AutocastPPO
    seen.clear()
    bf16, _, _ = train_ppo("ALE/Pong-v5", dataclasses.replace(cfg, precision="bfloat16"), 64, seed=3,
                           out=tmp_path / "b", max_steps=50)
    assert isinstance(bf16, AutocastPPO)
    cnn = [on for kind, width, on in seen if kind == "conv" or width == 512]
    heads = [on for kind, width, on in seen if kind == "linear" and width in (1, 6)]  # value, Pong's 6 actions
    assert cnn and all(cnn) and heads and not any(heads)
    for a, b in zip(fp32.policy.parameters(), bf16.policy.parameters(), strict=True):
        assert b.dtype == torch.float32
        torch.testing.assert_close(a, b, rtol=0, atol=0.02)
    # frames scaled in bfloat16 in one pass: the features of SB3's float32 scaling and autocast's cast, bit for bit
    from lerp.algorithms.ppo import bfloat16_features

    frames = torch.randint(0, 256, (8, 4, 84, 84)).float()
    with torch.no_grad():
        with torch.autocast("cpu", dtype=torch.bfloat16):
            expected = bf16.policy.extract_features(frames).float()
        with bfloat16_features(bf16.policy, "cpu"):
            got = bf16.policy.extract_features(frames)
    assert got.dtype == torch.float32 and torch.equal(got, expected)
    hopper = task_spaces("Hopper-v5")[0]
    assert ppo_precision("auto", hopper) == "float32" == ppo_precision("float32", task_spaces("ALE/Pong-v5")[0])
    with pytest.raises(LerpError, match="vectors"):
        ppo_precision("bfloat16", hopper)
    from lerp.config import resolve

    with pytest.raises(LerpError, match="vectors"):  # refused with the run's config, before any stage runs
        resolve("Hopper-v5", "smoke", overrides={"ppo": {"precision": "bfloat16"}})


def test_actor_init_makes_the_learner_act_as_the_given_policy(tmp_path):
    """``ActorInit`` (``--learner-init bc``): the saved learner's mean action is the given policy's on its
    states, through the observation normaliser it starts, and its std is the one asked for."""
    from lerp.algorithms.ppo import ActorInit, current_policy, make_ppo

    rng = np.random.default_rng(0)
    states = (rng.normal(size=(600, 11)) * rng.uniform(0.1, 5.0, size=11) + 3.0).astype(np.float32)
    w = rng.normal(size=(11, 3)).astype(np.float32) / 4
    actions = np.tanh((states - 3.0) @ w).astype(np.float32)
    venv = make_venv("Hopper-v5", SMALL, 0)
    ppo = make_ppo(SMALL, venv, 0, None)
    before = current_policy(ppo, venv, deterministic=True).act(states, rng)
    mse = ActorInit(states, actions, log_std=-1.5, updates=1500).apply(ppo, venv, seed=0)
    policy = current_policy(ppo, venv, deterministic=True)
    after = policy.act(states, rng)
    assert mse < 0.01 and np.mean((after - actions) ** 2) < 0.01 < np.mean((before - actions) ** 2)
    np.testing.assert_allclose(policy.obs_mean, states.mean(0), rtol=1e-5)
    np.testing.assert_allclose(ppo.policy.log_std.detach().numpy(), -1.5)


def test_critic_warmup_holds_the_cloned_actor_while_the_critic_learns(tmp_path):
    """``--critic-warmup 2``: PPO's first two updates leave every actor parameter (hidden layers, mean head,
    log std) exactly as BC's regression made it while the critic's move; the third update moves the actor."""
    from lerp.algorithms.ppo import ActorInit, actor_parameters

    rng = np.random.default_rng(0)
    states = rng.normal(size=(300, 11)).astype(np.float32)
    actions = np.tanh(states[:, :3]).astype(np.float32)
    seen: list[tuple[list[torch.Tensor], list[torch.Tensor]]] = []

    class Watch(BaseCallback):
        def _on_rollout_start(self) -> None:  # after the previous rollout's update
            policy = self.model.policy
            actor = actor_parameters(policy)
            critic = [p for p in policy.parameters() if all(p is not a for a in actor)]
            seen.append(([p.detach().clone() for p in actor], [p.detach().clone() for p in critic]))

        def _on_step(self) -> bool:
            return True

    steps = 4 * SMALL.n_envs * SMALL.n_steps
    train_ppo("Hopper-v5", SMALL, steps, seed=0, out=tmp_path, extra_callbacks=[Watch()],
              init=ActorInit(states, actions, updates=50, critic_warmup=2))

    def moved(a: list[torch.Tensor], b: list[torch.Tensor]) -> bool:
        return any(not torch.equal(x, y) for x, y in zip(a, b, strict=True))

    (a0, c0), (a1, c1), (a2, c2), (a3, _) = seen[:4]  # before any update, after the first, second and third
    assert not moved(a0, a1) and not moved(a1, a2) and moved(a2, a3)
    assert moved(c0, c1) and moved(c1, c2)
    assert json.loads((tmp_path / "init.json").read_text())["critic_warmup"] == 2


def test_bc_anchor_pulls_the_actor_back_toward_the_cloned_one_with_a_decaying_weight(tmp_path):
    """``--learner-anchor``: the KL is torch's Gaussian KL(teacher || actor) and 0 at the teacher itself; its weight
    falls linearly to 0 at the horizon; it joins every PPO gradient step of every update while the weight is above
    0; on the same seed, PPO with the anchor ends nearer the cloned actor than PPO without it."""
    import gymnasium as gym
    from torch.distributions import Normal, kl_divergence

    from lerp.algorithms.bc_anchor import BCAnchor
    from lerp.algorithms.ppo import ActorInit
    from lerp.policies import actor_head

    env = gym.make("Hopper-v5")  # Hopper's own states to clone on, the kind the rollouts visit
    obs, _ = env.reset(seed=0)
    states_list = []
    for _ in range(300):
        states_list.append(obs)
        obs, _, done, trunc, _ = env.step(0.3 * np.tanh(obs[:3] - obs[5:8]))
        if done or trunc:
            obs, _ = env.reset()
    states = np.array(states_list, np.float32)
    actions = np.tanh(states[:, 5:8]).astype(np.float32)
    cfg = PPOConfig(n_envs=2, n_steps=64, batch_size=32, n_epochs=4)
    updates = 6
    steps = updates * cfg.n_envs * cfg.n_steps
    kl_after: dict[float, float] = {}
    for weight in (0.0, 20.0):
        out = tmp_path / str(weight)
        out.mkdir()
        ppo, venv, _ = train_ppo("Hopper-v5", cfg, steps, seed=0, out=out,
                                 init=ActorInit(states, actions, updates=50, anchor=weight, anchor_steps=2 * steps))
        anchor = getattr(ppo, "bc_anchor", None)
        seen = ppo.rollout_buffer.observations.reshape(-1, 11)  # the last rollout's states, as PPO saw them
        x = torch.as_tensor(seen, dtype=torch.float32)
        if weight:
            assert anchor is not None and json.loads((out / "init.json").read_text())["anchor"] == weight
            assert anchor.weight_at(0) == weight and anchor.weight_at(steps) == pytest.approx(weight / 2)
            assert anchor.weight_at(2 * steps) == 0 and anchor.weight_at(3 * steps) == 0
            # every update's every gradient step: 4 epochs x 128 / 32 minibatches
            assert [h["steps"] for h in anchor.history] == [16] * updates
            assert [h["weight"] for h in anchor.history] == [anchor.weight_at(128 * (i + 1)) for i in range(updates)]
            with torch.no_grad():
                mean = anchor.teacher_mean(seen)
                ours = anchor.kl(ppo.policy, x, mean)
                theirs = kl_divergence(Normal(mean, anchor.log_std.exp()),
                                       Normal(actor_head(ppo.policy, x), ppo.policy.log_std.exp())).sum(-1).mean()
            assert float(ours) == pytest.approx(float(theirs), rel=1e-4)
            kl_after[weight] = float(ours)
        else:
            assert anchor is None
            itself = BCAnchor(ppo, venv, 1.0, 1, seed=0)  # the trained actor as its own teacher: KL 0
            with torch.no_grad():
                assert float(itself.kl(ppo.policy, x, itself.teacher_mean(seen))) == pytest.approx(0.0, abs=1e-5)
            # the cloned actor (the same regression) as the teacher of the run without the anchor
            (tmp_path / "clone").mkdir()
            clone, clone_venv, _ = train_ppo("Hopper-v5", cfg, 0, seed=0, out=tmp_path / "clone",
                                             init=ActorInit(states, actions, updates=50))
            teacher = BCAnchor(clone, clone_venv, 1.0, 1, seed=0)
            with torch.no_grad():
                mean = teacher.teacher_mean(np.asarray(clone_venv.normalize_obs(venv.unnormalize_obs(seen))))
                kl_after[weight] = float(teacher.kl(ppo.policy, x, mean))
    assert kl_after[20.0] < 0.6 * kl_after[0.0], kl_after  # measured: 0.65 against 1.45


def test_an_anchored_learner_goes_on_from_its_snapshot_with_the_same_teacher_and_schedule(tmp_path):
    """A learner with the anchor, stopped after its first snapshot and started again, goes on from the snapshot
    with the teacher an uninterrupted run has (made again from the same regression) and the weight of the step it
    goes on at: the schedule is read from the step count, not from the process."""
    from lerp.algorithms.ppo import ActorInit, Snapshotting

    rng = np.random.default_rng(0)
    states = rng.normal(size=(200, 11)).astype(np.float32)
    actions = np.tanh(states[:, :3]).astype(np.float32)
    rollout = SMALL.n_envs * SMALL.n_steps
    init = ActorInit(states, actions, updates=20, anchor=1.0, anchor_steps=8 * rollout)
    snaps = Snapshotting(tmp_path / "snapshot", 2 * rollout, "fp", {})
    (tmp_path / "a").mkdir()
    first, _, _ = train_ppo("Hopper-v5", SMALL, 3 * rollout, seed=0, out=tmp_path / "a", init=init,
                            snapshots=snaps)
    (tmp_path / "b").mkdir()
    whole, _, _ = train_ppo("Hopper-v5", SMALL, 4 * rollout, seed=0, out=tmp_path / "b", init=init)
    again, _, _ = train_ppo("Hopper-v5", SMALL, 4 * rollout, seed=0, out=tmp_path / "a", init=init,
                            snapshots=snaps)
    assert json.loads((tmp_path / "a" / "resumed.json").read_text())[0]["from_timesteps"] == 2 * rollout
    a, b = again.bc_anchor, whole.bc_anchor
    for x, y in zip([*a.actor.parameters(), *a.head.parameters(), a.log_std],
                    [*b.actor.parameters(), *b.head.parameters(), b.log_std], strict=True):
        assert torch.equal(x, y)
    assert np.array_equal(a.obs_mean, b.obs_mean) and np.array_equal(a.obs_var, b.obs_var)
    # the resumed process's updates: those after its snapshot at 2 rollouts, at the uninterrupted run's weights
    assert [h["timesteps"] for h in a.history] == [3 * rollout, 4 * rollout]
    assert [h["weight"] for h in a.history] == [h["weight"] for h in b.history][2:]
    assert first.bc_anchor.history[-1]["timesteps"] == 3 * rollout


def test_learner_starts_from_bc_end_to_end(tmp_path):
    """``--learner-init bc`` in a run: BC's stage enters the learner's inputs (so its fingerprint), the fit is
    written beside the curve; ``scratch`` leaves the learner's inputs as they were; discrete actions refused."""
    import json

    from lerp.cli import main

    out = tmp_path / "bc-init"
    assert main(["run", "--task", "Hopper-v5", "--preset", "smoke", "--out", str(out), "--learner-init", "bc"]) == 0
    assert set(json.loads((out / "rl" / "config.json").read_text())["inputs"]) == {"reward", "bc"}
    assert json.loads((out / "rl" / "init.json").read_text())["mse"] < 0.05
    scratch = tmp_path / "scratch"
    assert main(["run", "--task", "Hopper-v5", "--preset", "smoke", "--out", str(scratch), "--reuse", str(out),
                 "--until", "rl", "--learner-init", "scratch"]) == 0
    assert set(json.loads((scratch / "rl" / "config.json").read_text())["inputs"]) == {"reward"}
    assert not (scratch / "rl" / "init.json").exists()
    # the anchor toward BC: a new learner (its fingerprint), recorded beside the fit and in the report's learner
    anchored = tmp_path / "anchored"
    assert main(["run", "--task", "Hopper-v5", "--preset", "smoke", "--out", str(anchored), "--reuse", str(out),
                 "--learner-init", "bc", "--learner-anchor", "2", "--learner-anchor-steps", "1000"]) == 0
    assert json.loads((anchored / "rl" / "init.json").read_text())["anchor"] == 2
    rl_fp = lambda run: json.loads((run / "rl" / "config.json").read_text())["fingerprint"]  # noqa: E731
    assert rl_fp(anchored) != rl_fp(out)
    learner = json.loads((anchored / "report.json").read_text())["learner"]
    assert (learner["anchor"], learner["anchor_steps"]) == (2, 1000)
    assert json.loads((out / "report.json").read_text())["learner"]["anchor"] == 0
    assert main(["run", "--task", "CartPole-v1", "--preset", "smoke", "--out", str(tmp_path / "cp"),
                 "--learner-init", "bc"]) == 2


def test_each_task_family_gets_its_learner_start():
    """The learner starts from BC at the quick preset on the MuJoCo tasks that end at a fall (their
    ``TaskSpec.learner_init``), from scratch on HalfCheetah, on discrete or image tasks and at the smoke and
    paper presets; every method's learner follows the preset, and an explicit option wins."""
    from lerp.config import resolve
    from lerp.envs import families

    for family in families().values():
        for spec in family.tasks.values():
            for preset in ("smoke", "quick", "paper"):
                want = "bc" if (family.name == "mujoco" and spec.terminates and preset == "quick") else "scratch"
                assert resolve(spec.name, preset).rl.learner_init == want, (spec.name, preset)
    for method in ("drex", "lerp-l", "less", "gail", "airl", "ssrr", "me-irl", "giril"):
        assert resolve("Walker2d-v5", "quick", method=method).rl.learner_init == "bc"
    assert resolve("Hopper-v5", "quick", overrides={"rl": {"learner_init": "scratch"}}).rl.learner_init == "scratch"


def test_ant_reads_neither_contact_forces_nor_joint_angles_at_the_quick_preset_only(tmp_path):
    """Ant-v5's quick preset masks the reward's joint-angle and contact-force entries and starts the learner at log
    std -2, for every method that trains a reward; no other task or preset changes, an explicit option wins, and
    a run folder made before (the whole observation, log std -1) is continued with its saved settings."""
    import json

    from lerp.cli import build_parser, config_from_args
    from lerp.config import fingerprint_view, ignored_obs, resolve, to_dict
    from lerp.envs import families

    for method in ("lerp", "drex", "lerp-l", "less", "ssrr"):
        cfg = resolve("Ant-v5", "quick", method=method)
        assert (cfg.reward.ignore_obs, cfg.rl.learner_log_std) == ("5:13,27:105", -2.0), method
    assert ignored_obs(resolve("Ant-v5", "quick").reward.ignore_obs, 105) == [*range(5, 13), *range(27, 105)]
    for family in families().values():
        for spec in family.tasks.values():
            for preset in ("smoke", "quick", "paper"):
                if (spec.name, preset) != ("Ant-v5", "quick"):
                    cfg = resolve(spec.name, preset)
                    assert (cfg.reward.ignore_obs, cfg.rl.learner_log_std) == ("", -1.0), (spec.name, preset)
    assert resolve("Ant-v5", "quick", overrides={"reward": {"ignore_obs": ""}}).reward.ignore_obs == ""
    old = resolve("Ant-v5", "quick", overrides={"reward": {"ignore_obs": ""}, "rl": {"learner_log_std": -1.0}})
    (tmp_path / "config.json").write_text(json.dumps(to_dict(old)))
    cfg, _ = config_from_args(build_parser().parse_args(["run", "--out", str(tmp_path)]))
    assert (cfg.reward.ignore_obs, cfg.rl.learner_log_std) == ("", -1.0)
    assert "ignore_obs" not in fingerprint_view(cfg.reward)


def test_a_folder_made_with_the_scratch_start_keeps_it(tmp_path):
    """A run folder whose saved config starts the learner from scratch (made before the BC start was Hopper's
    default) is continued with that start, and its learner's fingerprint holds no new setting."""
    import json

    from lerp.cli import build_parser, config_from_args
    from lerp.config import fingerprint_view, resolve, to_dict

    old = resolve("Hopper-v5", "quick", overrides={"rl": {"learner_init": "scratch"}})
    (tmp_path / "config.json").write_text(json.dumps(to_dict(old)))
    cfg, _ = config_from_args(build_parser().parse_args(["run", "--out", str(tmp_path)]))
    assert cfg.rl.learner_init == "scratch" and "learner_init" not in fingerprint_view(cfg.rl)
    assert fingerprint_view(resolve("Hopper-v5", "quick").rl)["learner_init"] == "bc"


def test_checkpoint_scores_cap_their_episodes_at_the_configured_length(tmp_path):
    """The freeze test scores a checkpoint over ``episodes`` episodes of at most ``max_steps_per_episode``
    steps: with CartPole's reward of 1 per step, a cap of 12 steps caps every checkpoint's score at 12."""
    ckpt = Checkpoints(tmp_path / "ck", "CartPole-v1", seed=0, every=256, max_steps=768, unseen_steps=0,
                       target=None, deterministic=True, net_arch=(64, 64), episodes=2, max_steps_per_episode=12)
    train_ppo("CartPole-v1", SMALL, 768, seed=0, out=tmp_path, extra_callbacks=[ckpt])
    assert len(ckpt.saved) == 3 and all(c["eval_return"] <= 12 for c in ckpt.saved)
    assert any(c["eval_return"] == 12 for c in ckpt.saved)


def test_the_lean_forward_gives_sb3s_actions_values_and_log_probs_bit_for_bit():
    """MlpActorCritic (what PPO trains on vector observations) against SB3's own forward on the same weights
    and the same random stream, sampling and deterministic; the saved file names SB3's class."""
    from stable_baselines3.common.policies import ActorCriticPolicy

    from lerp.algorithms.ppo import make_ppo
    from lerp.nets.actor_critic import MlpActorCritic

    venv = make_venv(TASK, SMALL, seed=0)
    policy = make_ppo(SMALL, venv, seed=0, tensorboard=None).policy
    assert isinstance(policy, MlpActorCritic) and policy._lean()
    with torch.no_grad():
        policy.log_std.fill_(-0.3)
    obs = torch.randn(7, venv.observation_space.shape[0])
    for deterministic in (False, True):
        torch.manual_seed(3)
        ours = policy(obs, deterministic)
        after_ours = torch.rand(1)
        torch.manual_seed(3)
        theirs = ActorCriticPolicy.forward(policy, obs, deterministic)
        assert torch.equal(after_ours, torch.rand(1))  # the same draws were taken from the stream
        for a, b in zip(ours, theirs, strict=True):
            assert a.shape == b.shape and torch.equal(a, b)
    assert _sb3_name(policy) == "ActorCriticPolicy"


def _sb3_name(policy):
    from lerp.policies import _sb3_class

    return _sb3_class(policy)


def test_target_kl_stops_a_rollouts_epochs_early():
    """``--target-kl``: PPO leaves a rollout's remaining epochs once an update's approx_kl passes 1.5 x the
    target; unset, every epoch runs (the reference)."""
    import dataclasses

    from lerp.algorithms.ppo import make_ppo

    updates = {}
    cfg = dataclasses.replace(SMALL, n_epochs=5)
    for target in (None, 1e-6):
        ppo = make_ppo(cfg, make_venv("Hopper-v5", cfg, 0), 0, None, target_kl=target)
        assert ppo.target_kl == target
        ppo.learn(total_timesteps=2 * cfg.n_envs * cfg.n_steps)
        updates[target] = ppo._n_updates
    assert updates[None] == 2 * 5 and 2 <= updates[1e-6] < 2 * 5  # at least one epoch a rollout, then stopped
