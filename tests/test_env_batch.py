"""The lean steps of :mod:`lerp.envs.batch`: every registered one gives gymnasium's own numbers bit for bit
(observations, rewards, terminations, time limit, progress, across resets), and what the pipeline runs on
them (noise rollouts, PPO) is the same as on gymnasium's step."""

import numpy as np
import pytest
import torch

from lerp.algorithms.ppo import train_ppo
from lerp.config import PPOConfig
from lerp.data.rollouts import collect, noise_rollouts
from lerp.envs import families, make_batch, make_env, task_spaces
from lerp.envs.vecenv import BatchVecEnv
from lerp.nets import mlp
from lerp.policies import BCPolicy

LEAN_TASKS = sorted(name for fam in families().values() for name in fam.lean)


def test_every_mujoco_task_has_a_lean_step():
    assert LEAN_TASKS == ["Ant-v5", "HalfCheetah-v5", "Hopper-v5", "Humanoid-v5", "Walker2d-v5"]


@pytest.mark.parametrize("task", LEAN_TASKS)
def test_lean_step_is_gymnasiums_step_bit_for_bit(task):
    """Random actions large enough to make Hopper and Walker fall often, 1100 steps of 3 slots (so the time
    limit is reached as well as the falls), each slot reset as soon as its episode ends."""
    n = 3
    plain = [make_env(task) for _ in range(n)]
    batch = make_batch(task, n=n)
    assert batch.lean is not None
    rng = np.random.default_rng(0)
    for k in range(n):
        np.testing.assert_array_equal(plain[k].reset(seed=5 + k)[0], batch.reset(k, seed=5 + k))
    ends = {"term": 0, "trunc": 0}
    dim = plain[0].action_space.shape[0]
    for t in range(1100):
        acts = rng.uniform(-1, 1, (n, dim)).astype(np.float32) * (1.0 if t % 400 < 200 else 0.1)
        slots = np.arange(n) if t % 7 else np.array([2, 0])  # now and then a subset, out of order
        obs, rews, term, trunc, prog = batch.step(slots, acts[: len(slots)])
        for j, k in enumerate(slots):
            o, r, te, tr, info = plain[k].step(acts[j])
            np.testing.assert_array_equal(o, obs[j])
            assert (r, te, tr, info["progress"]) == (rews[j], term[j], trunc[j], prog[j]), (t, k)
            if te or tr:
                ends["term" if te else "trunc"] += 1
                np.testing.assert_array_equal(plain[k].reset()[0], batch.reset(k))
    if task == "HalfCheetah-v5":
        assert ends == {"term": 0, "trunc": 2}  # slots 0 and 2, stepped at every t, reach 1000 steps
    else:
        assert ends["term"] >= 5  # falls (Ant: its torso leaving 0.2-1.0 m)


def _bc(task: str) -> BCPolicy:
    obs_space, act_space = task_spaces(task)
    d, a = obs_space.shape[0], act_space.shape[0]
    torch.manual_seed(0)
    return BCPolicy(mlp(d, (32, 32), a), np.zeros(d, np.float32), np.ones(d, np.float32), obs_space, act_space,
                    (32, 32))


@pytest.mark.parametrize("task", ["HalfCheetah-v5", "Hopper-v5", "Ant-v5"])
def test_noise_rollouts_are_the_same_with_and_without_the_lean_step(task, monkeypatch):
    lean = noise_rollouts(task, _bc(task), [0.0, 0.5, 1.0], 2, seed=3, max_steps=300)
    monkeypatch.setenv("LERP_LEAN_STEP", "0")
    plain = noise_rollouts(task, _bc(task), [0.0, 0.5, 1.0], 2, seed=3, max_steps=300)
    assert len(lean) == len(plain) == 6
    for a, b in zip(lean, plain, strict=True):
        for field in ("obs", "acts", "rews"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
        assert (a.terminated, a.progress, a.eta) == (b.terminated, b.progress, b.eta)
    assert collect(task, _bc(task), 1, seed=0)[0].rews.dtype == np.float64


def test_ppo_learns_the_same_weights_on_the_lean_step(tmp_path, monkeypatch):
    """Two PPO updates on Hopper (episodes end by falls and resets in between), lean step, lean forward pass
    and lean update (:class:`~lerp.nets.actor_critic.MlpActorCritic`, Adam's ``foreach`` loop) against
    gymnasium's step, SB3's ``MlpPolicy`` and SB3's optimiser settings: the same weights, the same
    VecNormalize statistics, the same episodes."""
    import lerp.algorithms.ppo as ppo_module

    cfg = PPOConfig(n_envs=4, n_steps=256, batch_size=64, n_epochs=2)
    ppo, venv, cb = train_ppo("Hopper-v5", cfg, 2048, seed=1, out=tmp_path / "lean")
    assert isinstance(venv.venv.venv, BatchVecEnv)  # VecNormalize -> RewardVecEnv -> the batch
    assert ppo.policy.optimizer.param_groups[0]["foreach"] is True
    monkeypatch.setenv("LERP_LEAN_STEP", "0")
    monkeypatch.setattr(ppo_module, "sb3_policy_for", lambda space: "MlpPolicy")
    monkeypatch.setattr(ppo_module, "ADAM", {"eps": 1e-5})  # SB3's own: on CPU, torch's per-parameter loop
    ppo2, venv2, cb2 = train_ppo("Hopper-v5", cfg, 2048, seed=1, out=tmp_path / "plain")
    assert not isinstance(venv2.venv.venv, BatchVecEnv)
    assert type(ppo.policy).__name__ == "MlpActorCritic" and type(ppo2.policy).__name__ == "ActorCriticPolicy"
    assert not ppo2.policy.optimizer.param_groups[0]["foreach"]
    for (name, p), (_, q) in zip(ppo.policy.state_dict().items(), ppo2.policy.state_dict().items(), strict=True):
        assert torch.equal(p, q), name
    np.testing.assert_array_equal(venv.obs_rms.mean, venv2.obs_rms.mean)
    assert list(cb.true_returns) == list(cb2.true_returns) and len(cb.true_returns) > 4
    assert list(cb.x_progress) == list(cb2.x_progress)


def test_an_environment_made_with_other_options_keeps_gymnasiums_step():
    """The lean step assumes the task's defaults: made with other options, the batch steps the environment
    itself (here Hopper with another healthy range, which the lean step would otherwise not know about)."""
    import gymnasium as gym

    from lerp.envs.mujoco import ProgressInfo

    assert make_batch("Hopper-v5", n=1).lean is not None
    other = ProgressInfo(gym.make("Hopper-v5", healthy_z_range=(0.9, float("inf"))))
    batch = make_batch("Hopper-v5", [other])
    assert batch.lean is None
    batch.reset(0, seed=0)
    assert batch.step([0], np.zeros((1, 3), np.float32))[0].shape == (1, 11)
