"""The learned reward replaces the ground truth in RL: the learner never sees it, but it is logged."""

import numpy as np
import pytest
import torch

from lerp import RewardModel
from lerp.config import PPOConfig
from lerp.rl import RewardVecEnv, make_venv
from lerp.tasks import get_task

TASK = "Hopper-v5"


def model_for(task: str) -> RewardModel:
    spec = get_task(task)
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    model = RewardModel(spec.obs_dim, spec.act_dim, (16, 16), 2, False,
                        rng.normal(size=spec.obs_dim), rng.uniform(0.5, 2.0, size=spec.obs_dim))
    model.out_std.copy_(torch.tensor([2.0, 0.5]))
    model.out_floor.copy_(torch.tensor([0.3, -0.2]))
    return model


@pytest.mark.parametrize("norm", ["scale", "floor"])
def test_learned_reward_replaces_truth_and_uses_the_terminal_state(norm):
    """Reward = mean over members of (member(s_{t+1}) - floor) / out_std - c |a|^2 (floor = 0 for
    ``scale``); at a fall s_{t+1} is the true last state (not the reset one), and the true reward only
    reaches ``info``."""
    model = model_for(TASK)
    cfg = PPOConfig(n_envs=2)
    venv = make_venv(TASK, cfg, seed=0, model=model, reward_norm=norm, ctrl_cost=0.5)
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
        truth = np.array([info["true_reward"] for info in infos])
        assert not np.allclose(rews, truth)
        saw_done |= bool(dones.any())
    assert saw_done, "random actions should make Hopper fall within 300 steps"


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
            assert ep["l"] > 0 and np.isfinite(ep["x_progress"])
            return
    raise AssertionError("no episode ended")
