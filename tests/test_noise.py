"""Eq. (10) as the pipeline runs it: ``collect(..., noise=True)`` replaces each action with probability eta
by a uniform one, labels the episodes, degrades the return, and is reproducible from a seed."""

import numpy as np
import pytest
from gymnasium import spaces

from lerp import LerpError
from lerp.data.rollouts import collect, noise_rollouts
from lerp.policies import inject_noise


class Still:
    """Zero torques: on Hopper-v5 it stays up for about 150 steps; random torques topple it sooner."""

    def act(self, obs, rng):
        return np.zeros((len(obs), 3), np.float32)


class Left:
    """CartPole: always push left (action 0)."""

    def act(self, obs, rng):
        return np.zeros(len(obs), np.int64)


@pytest.mark.parametrize("eta", [0.0, 0.25, 0.75])
def test_collect_replaces_actions_at_rate_eta_box(eta):
    trajs = collect("Hopper-v5", Still(), 6, seed=0, max_steps=200, eta=eta, noise=True)
    acts = np.concatenate([t.acts for t in trajs])
    replaced = (np.abs(acts).sum(1) > 0).mean()  # the base policy's action is exactly zero
    assert abs(replaced - eta) < 0.06, (eta, replaced, len(acts))
    assert (acts >= -1).all() and (acts <= 1).all()
    assert all(t.eta == eta for t in trajs)


def test_collect_replaces_actions_uniformly_over_a_discrete_space():
    trajs = collect("CartPole-v1", Left(), 30, seed=0, max_steps=500, eta=0.8, noise=True)
    acts = np.concatenate([t.acts for t in trajs])
    assert acts.dtype == np.int64 and set(np.unique(acts)) <= {0, 1}
    # replaced with p = 0.8, and a replacement is 'right' half the time: P(action = 1) = 0.4
    assert abs((acts == 1).mean() - 0.4) < 0.05, (acts == 1).mean()


def test_noise_rollouts_label_each_level_and_degrade_the_return():
    trajs = noise_rollouts("Hopper-v5", Still(), [0.0, 0.5, 1.0], 4, seed=0, max_steps=300)
    assert [t.eta for t in trajs] == [0.0] * 4 + [0.5] * 4 + [1.0] * 4
    ret = {eta: np.mean([t.ret for t in trajs if t.eta == eta]) for eta in (0.0, 0.5, 1.0)}
    assert ret[0.0] > 2 * ret[0.5] and ret[0.0] > 2 * ret[1.0]


def test_inject_noise_rejects_eta_outside_unit_interval():
    with pytest.raises(LerpError, match=r"\[0, 1\]"):
        inject_noise(np.zeros((3, 2)), np.array([0.1, 1.2, 0.0]), spaces.Box(-1, 1, (2,)),
                     np.random.default_rng(0))


def test_rollouts_are_deterministic_given_the_seed():
    a = collect("Hopper-v5", Still(), 2, seed=11, max_steps=50, eta=0.5, noise=True)
    b = collect("Hopper-v5", Still(), 2, seed=11, max_steps=50, eta=0.5, noise=True)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.obs, y.obs)
        np.testing.assert_array_equal(x.acts, y.acts)
    c = collect("Hopper-v5", Still(), 2, seed=12, max_steps=50, eta=0.5, noise=True)
    assert not np.array_equal(a[0].obs, c[0].obs)


def test_reused_environments_change_nothing():
    """collect() keeps its environments for later calls (making them is the cost); an episode is the same
    whether its environment is fresh or ran other episodes before, in whatever order."""
    from lerp.data import rollouts

    rollouts._POOL.pop("Hopper-v5", None)
    fresh = collect("Hopper-v5", Still(), 3, seed=21, max_steps=40, eta=0.7, noise=True)
    pool = list(rollouts._POOL["Hopper-v5"])
    collect("Hopper-v5", Still(), 5, seed=4, max_steps=60, eta=0.3, noise=True)  # other episodes, more envs
    again = collect("Hopper-v5", Still(), 3, seed=21, max_steps=40, eta=0.7, noise=True)
    assert rollouts._POOL["Hopper-v5"][:3] == pool  # the same environment objects were used again
    for x, y in zip(fresh, again, strict=True):
        np.testing.assert_array_equal(x.obs, y.obs)
        np.testing.assert_array_equal(x.acts, y.acts)
        np.testing.assert_array_equal(x.rews, y.rews)
