"""Eq. (10) noise injection degrades the return; rollouts are reproducible from a seed."""

import numpy as np
import pytest

from lerp import LerpError
from lerp.policies import NoisyPolicy
from lerp.rollouts import collect
from lerp.tasks import action_bounds


class Still:
    """Zero torques: on Hopper-v5 it stays up for about 150 steps; random torques topple it sooner."""

    def act(self, obs, rng):
        return np.zeros((len(obs), 3), np.float32)


def test_noise_degrades_the_return():
    low, high = action_bounds("Hopper-v5")
    ret = {}
    for eta in (0.0, 0.5, 1.0):
        trajs = collect("Hopper-v5", NoisyPolicy(Still(), eta, low, high), 4, seed=0, max_steps=300, eta=eta)
        ret[eta] = np.mean([t.ret for t in trajs])
        assert all(t.eta == eta for t in trajs)
    assert ret[0.0] > 2 * ret[0.5] and ret[0.0] > 2 * ret[1.0]


def test_noisy_policy_mixes_at_rate_eta():
    low, high = -np.ones(3, np.float32), np.ones(3, np.float32)
    p = NoisyPolicy(Still(), 0.3, low, high)
    acts = p.act(np.zeros((20000, 5), np.float32), np.random.default_rng(0))
    assert abs((np.abs(acts).sum(1) > 0).mean() - 0.3) < 0.02
    assert (acts >= low).all() and (acts <= high).all()
    with pytest.raises(LerpError, match="outside"):
        NoisyPolicy(Still(), 1.2, low, high)


def test_rollouts_are_deterministic_given_the_seed():
    low, high = action_bounds("Hopper-v5")
    pol = NoisyPolicy(Still(), 0.5, low, high)
    a = collect("Hopper-v5", pol, 2, seed=11, max_steps=50)
    b = collect("Hopper-v5", pol, 2, seed=11, max_steps=50)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.obs, y.obs)
        np.testing.assert_array_equal(x.acts, y.acts)
