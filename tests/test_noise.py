"""Eq. (10) as the pipeline runs it: ``collect(..., noise=True)`` replaces each action with probability eta
by a uniform one, labels the episodes, degrades the return, and is reproducible from a seed."""

import numpy as np
import pytest
from gymnasium import spaces

from lerp import LerpError
from lerp.data.rollouts import collect, noise_rollouts
from lerp.policies import inject_noise


class Still:
    """Zero torques (``dim`` actuators, Hopper-v5's 3 by default): on Hopper-v5 it stays up for about 150 steps;
    random torques topple it sooner."""

    def __init__(self, dim=3):
        self.dim = dim

    def act(self, obs, rng):
        return np.zeros((len(obs), self.dim), np.float32)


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


class Hidden:
    """The same policy without its ``acts_by_row`` flag: collect then acts on every row and injects after."""

    def __init__(self, policy):
        self.policy = policy

    def act(self, obs, rng):
        return self.policy.act(obs, rng)


def _bc(task, hidden, precision="float32"):
    import torch

    from lerp.envs import task_spaces
    from lerp.nets import body_for
    from lerp.policies import BCPolicy, bc_outputs

    obs_space, act_space = task_spaces(task)
    torch.manual_seed(0)
    image = len(obs_space.shape) == 3
    mean = np.zeros(1 if image else obs_space.shape[0], np.float32)
    std = np.full(len(mean), 255.0 if image else 1.0, np.float32)
    return BCPolicy(body_for(obs_space, 0, hidden, bc_outputs(act_space)), mean, std, obs_space, act_space,
                    hidden).in_precision(precision)


@pytest.mark.skipif(__import__("importlib").util.find_spec("ale_py") is None, reason="ale-py not installed")
@pytest.mark.parametrize("sample", [False, True])
def test_noisy_act_gives_the_episodes_of_acting_on_every_row_then_injecting(sample):
    """BC's bfloat16 CNN gives a row the same bits at any batch size, so noisy_act draws BC's own random numbers
    for every row first (sampling: one uniform a row, as act would), tosses eq. (10)'s coins and runs the network
    on the rows that keep its action only: the same Atari episodes as the policy on every row then inject_noise
    (what any other policy gets), stack for stack and action for action, from the same seed, greedy or sampling.
    BC in float32 is not asked row by row."""
    import torch

    from lerp.nets import resolve_precision

    assert not _bc("Hopper-v5", (64, 64)).acts_by_row
    assert not _bc("ALE/Pong-v5", ()).acts_by_row
    if resolve_precision("auto") != "bfloat16":
        pytest.skip("no native bfloat16 on this CPU")
    bc = _bc("ALE/Pong-v5", ())
    # an untrained CNN gives nearly the same logits on every Pong frame (it would always pick one action, and
    # any batch would agree): centre its last layer on these games' frames and sharpen it, so that the greedy
    # action moves with the pixels and a changed bit shows
    probe = np.concatenate([t.obs for t in collect("ALE/Pong-v5", bc, 2, seed=3, max_steps=80)])
    last = [m for m in bc.net.modules() if isinstance(m, torch.nn.Linear)][-1]
    with torch.no_grad():
        centre = bc.logits_or_actions(probe).mean(0)
        last.weight.mul_(300 if not sample else 3)  # sampling: a softmax that is not one-hot
        last.bias.mul_(300 if not sample else 3).sub_((300 if not sample else 3) * centre)
    bc.sample = sample
    policy = bc.in_precision("bfloat16")
    assert policy.acts_by_row and policy.sample == sample
    etas = [0.05, 0.25, 0.5, 0.75, 0.95] * 2
    fast = collect("ALE/Pong-v5", policy, 10, seed=3, max_steps=80, eta=etas, batch=10, noise=True)
    slow = collect("ALE/Pong-v5", Hidden(policy), 10, seed=3, max_steps=80, eta=etas, batch=10, noise=True)
    for x, y in zip(fast, slow, strict=True):
        np.testing.assert_array_equal(x.acts, y.acts)
        np.testing.assert_array_equal(x.obs, y.obs)
        assert x.eta == y.eta
    chosen = policy.act(np.ascontiguousarray(fast[0].obs), np.random.default_rng(0))
    assert len(np.unique(chosen)) >= 4  # BC's own choice follows the frames (or its softmax)


def test_noisy_act_shows_the_policy_only_the_rows_that_keep_its_action():
    from lerp.policies import noisy_act

    class Counting:
        acts_by_row = True

        def draws(self, n, rng):
            return None

        def act_given(self, obs, draws):
            seen.append(len(obs))
            return np.zeros((len(obs), 2), np.float32) + 0.5

        def act(self, obs, rng):
            return self.act_given(obs, self.draws(len(obs), rng))

    seen: list[int] = []
    space = spaces.Box(-1, 1, (2,))
    obs = np.zeros((1000, 3))
    out = noisy_act(Counting(), obs, np.full(1000, 0.8), space, np.random.default_rng(0))
    kept = (out == 0.5).all(1)
    assert seen == [int(kept.sum())] and 150 < seen[0] < 250
    assert noisy_act(Counting(), obs[:5], np.ones(5), space, np.random.default_rng(0)).shape == (5, 2)
    assert seen == [int(kept.sum())]  # eta = 1 on every row: the policy is not asked at all
    with pytest.raises(LerpError, match=r"\[0, 1\]"):
        noisy_act(Counting(), obs[:2], np.array([0.5, -0.1]), space, np.random.default_rng(0))


def _runs(acts: np.ndarray) -> list[int]:
    """Lengths of the runs of identical consecutive nonzero actions (Still's own action is exactly zero)."""
    bounds = np.r_[0, np.flatnonzero((acts[1:] != acts[:-1]).any(1)) + 1, len(acts)]
    return [int(end - begin) for begin, end in zip(bounds[:-1], bounds[1:], strict=True) if np.abs(acts[begin]).sum()]


@pytest.mark.parametrize("eta", [0.25, 0.75])
def test_held_noise_replaces_a_share_eta_in_segments_of_hold_steps(eta):
    """``hold=10``: each uniform action is held 10 steps (a segment cut only by the episode's end or by the next
    segment beginning right after), and the share of replaced actions is still eta."""
    trajs = collect("HalfCheetah-v5", Still(6), 6, seed=0, max_steps=1000, eta=eta, noise=True, hold=10)
    acts = np.concatenate([t.acts for t in trajs])
    replaced = (np.abs(acts).sum(1) > 0).mean()
    assert abs(replaced - eta) < 0.05, (eta, replaced)
    runs = [r for t in trajs for r in _runs(t.acts)[:-1]]  # the last run of an episode may be cut
    assert runs and all(r % 10 == 0 for r in runs), sorted(set(runs))  # back-to-back segments join up
    assert min(runs) == 10


def test_held_noise_of_one_step_is_eq_10_and_uniform_at_eta_one():
    """``hold=1`` gives the episodes of eq. (10) exactly; at eta = 1 held noise is the uniform policy held
    ``hold`` steps at a time (every action replaced), on a discrete space too."""
    a = collect("Hopper-v5", Still(), 3, seed=5, max_steps=80, eta=0.4, noise=True)
    b = collect("Hopper-v5", Still(), 3, seed=5, max_steps=80, eta=0.4, noise=True, hold=1)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.acts, y.acts)
    held = collect("CartPole-v1", Left(), 4, seed=0, max_steps=200, eta=1.0, noise=True, hold=5)
    for t in held:
        segments = t.acts[: len(t.acts) // 5 * 5].reshape(-1, 5)
        assert (segments == segments[:, :1]).all()  # one draw per 5 steps
    assert set(np.unique(np.concatenate([t.acts for t in held]))) == {0, 1}


def test_held_noise_rejects_a_hold_below_one():
    with pytest.raises(LerpError, match="at least 1"):
        collect("Hopper-v5", Still(), 1, seed=0, max_steps=10, eta=0.5, noise=True, hold=0)
