"""Transitions with each state stored once: the indexed layout of :meth:`Transitions.of` gives exactly the
arrays, batches and training runs that two arrays of s_t and s_{t+1} give, on vector states and on uint8
frame stacks, in about half the bytes."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch
from gymnasium import spaces

from lerp.algorithms.adversarial import DiscriminatorUpdates, GAILDiscriminator, make_discriminator
from lerp.data.frames import stack
from lerp.data.trajectories import Trajectory
from lerp.data.transitions import IndexedTransitions, Transitions, states
from lerp.envs.base import action_features
from lerp.rewards.giril import train_cvae, train_cvae_on

STACK = spaces.Box(0, 255, (4, 84, 84), np.uint8)


def two_arrays(trajs: list[Trajectory], act_space) -> Transitions:
    """The transitions as two arrays, s_t and s_{t+1}, each state of an episode's inside held twice: the
    reference the indexed layout must reproduce."""
    obs = np.concatenate([states(t.obs[:-1]) for t in trajs])
    nxt = np.concatenate([states(t.obs[1:]) for t in trajs])
    acts = np.concatenate([action_features(act_space, t.acts) for t in trajs]).astype(np.float32)
    dones = np.concatenate([np.arange(len(t)) == len(t) - 1 if t.terminated else np.zeros(len(t), bool)
                            for t in trajs])
    return Transitions(obs, acts, nxt, dones)


def vector_trajs(seed: int, act_space, lengths=(30, 17, 41)) -> list[Trajectory]:
    rng = np.random.default_rng(seed)
    out = []
    for k, n in enumerate(lengths):
        acts = (rng.integers(act_space.n, size=n) if isinstance(act_space, spaces.Discrete)
                else rng.uniform(-1, 1, (n, 2)).astype(np.float32))
        out.append(Trajectory(obs=rng.normal(size=(n + 1, 5)).astype(np.float32), acts=acts, rews=np.zeros(n),
                              terminated=k % 2 == 0))
    return out


def image_trajs(seed: int, lengths=(12, 7, 9), hw=(84, 84)) -> list[Trajectory]:
    """Frame-stacked episodes as a trajectory file loads them: read-only sliding views of their frames."""
    rng = np.random.default_rng(seed)
    out = []
    for k, n in enumerate(lengths):
        frames = rng.integers(0, 256, size=(n + 4, *hw), dtype=np.uint8)
        out.append(Trajectory(obs=stack(frames, 4), acts=rng.integers(3, size=n), rews=np.zeros(n),
                              terminated=k == 1))
    return out


CASES = {
    "vector-box": lambda: (vector_trajs(0, spaces.Box(-1, 1, (2,))), spaces.Box(-1, 1, (2,))),
    "vector-discrete": lambda: (vector_trajs(1, spaces.Discrete(4)), spaces.Discrete(4)),
    "uint8-stacks": lambda: (image_trajs(2, hw=(6, 5)), spaces.Discrete(3)),
}


def assert_same(a: Transitions, b: Transitions) -> None:
    for key in ("obs", "acts", "next_obs", "dones"):
        x, y = getattr(a, key), getattr(b, key)
        assert x.dtype == y.dtype and x.shape == y.shape, key
        np.testing.assert_array_equal(x, y, err_msg=key)


@pytest.mark.parametrize("case", list(CASES))
def test_indexed_transitions_give_the_arrays_and_batches_of_two_arrays(case):
    trajs, act_space = CASES[case]()
    tr, ref = Transitions.of(trajs, act_space), two_arrays(trajs, act_space)
    assert isinstance(tr, IndexedTransitions) and len(tr) == len(ref) == sum(len(t) for t in trajs)
    assert len(tr.states) == sum(len(t) + 1 for t in trajs)  # each state once
    assert tr.dones.sum() == sum(t.terminated for t in trajs)
    assert_same(tr.take(np.arange(len(tr))), ref)
    assert_same(Transitions(tr.obs, tr.acts, tr.next_obs, tr.dones), ref)
    rng_a, rng_b = np.random.default_rng(5), np.random.default_rng(5)
    for size in (1, 16, 64, len(tr)):
        assert_same(tr.take(rng_a.integers(len(tr), size=size)), ref.take(rng_b.integers(len(ref), size=size)))


class _Logger:
    def record(self, *args, **kwargs) -> None:
        pass


def discriminator_run(demos, recorded, obs_space, act_space, use_actions: bool, demo_trajs):
    """Two rollouts' discriminator updates of :class:`DiscriminatorUpdates` against ``demos``: the batches
    each step trained on, the history and the final weights."""
    torch.manual_seed(0)
    disc = make_discriminator(GAILDiscriminator, demo_trajs, obs_space, act_space, (16,), use_actions, 0.99)
    updates = DiscriminatorUpdates(disc, demos, act_space, updates=3, batch_size=8, seed=3)
    batches = []
    step = disc.step

    def recording_step(opt, gen, dem, log_pi, precision):
        batches.append((gen, dem))
        return step(opt, gen, dem, log_pi, precision)

    disc.step = recording_step  # type: ignore[method-assign]
    for rollout in recorded:
        updates.model = SimpleNamespace(get_env=lambda rollout=rollout: SimpleNamespace(recorded=list(rollout)),
                                        logger=_Logger())
        updates._on_rollout_end()
    return batches, updates.history, {k: v.clone() for k, v in disc.state_dict().items()}


def rollouts(trajs: list[Trajectory], act_space, n_envs: int = 2):
    """The learner's recorded steps ([n_envs, ...] each, as RewardVecEnv keeps them) from trajectories."""
    tr = two_arrays(trajs, act_space)
    raw = np.concatenate([t.acts for t in trajs])
    steps = [(tr.obs[i:i + n_envs], raw[i:i + n_envs], tr.next_obs[i:i + n_envs], tr.dones[i:i + n_envs])
             for i in range(0, len(tr) - n_envs + 1, n_envs)]
    return [steps[: len(steps) // 2], steps[len(steps) // 2:]]


@pytest.mark.parametrize("case", ["vector", "uint8-stacks"])
def test_discriminator_updates_train_on_the_same_batches(case):
    if case == "vector":
        act_space, obs_space = spaces.Box(-1, 1, (2,)), spaces.Box(-np.inf, np.inf, (5,))
        demo_trajs, gen_trajs, use_actions = vector_trajs(0, act_space), vector_trajs(9, act_space), True
    else:
        act_space, obs_space = spaces.Discrete(3), STACK
        demo_trajs, gen_trajs, use_actions = image_trajs(0), image_trajs(9, lengths=(8, 6)), False
    recorded = rollouts(gen_trajs, act_space)
    a = discriminator_run(Transitions.of(demo_trajs, act_space), recorded, obs_space, act_space, use_actions,
                          demo_trajs)
    b = discriminator_run(two_arrays(demo_trajs, act_space), recorded, obs_space, act_space, use_actions, demo_trajs)
    assert len(a[0]) == len(b[0]) == 6
    for (gen_a, dem_a), (gen_b, dem_b) in zip(a[0], b[0], strict=True):
        assert_same(gen_a, gen_b)
        assert_same(dem_a, dem_b)
    assert a[1] == b[1]
    for key in a[2]:
        torch.testing.assert_close(a[2][key], b[2][key], rtol=0, atol=0)


@pytest.mark.parametrize("case", ["vector", "uint8-stacks"])
def test_giril_cvae_trains_the_same_on_indexed_states(case):
    if case == "vector":
        act_space = spaces.Box(-1, 1, (2,))
        trajs, hidden, updates, batch = vector_trajs(0, act_space), (16,), 30, 16
    else:
        act_space, hidden, updates, batch = spaces.Discrete(3), (), 3, 4
        trajs = image_trajs(0, lengths=(5, 4))
    ref = two_arrays(trajs, act_space)
    raw = np.concatenate([t.acts for t in trajs])
    args = (hidden, updates, batch, 1e-3, 1.0, 10.0)
    model_a, hist_a = train_cvae_on(Transitions.of(trajs, act_space), act_space, *args, seed=4, show_progress=False,
                                    frame_mask=[(0, 10)])
    model_b, hist_b = train_cvae(ref.obs, raw, ref.next_obs, act_space, *args, seed=4, show_progress=False,
                                 frame_mask=[(0, 10)])
    assert hist_a == hist_b and len(hist_a) == 1
    b = model_b.state_dict()
    for key, value in model_a.state_dict().items():
        torch.testing.assert_close(value, b[key], rtol=0, atol=0)


def test_indexed_image_transitions_hold_each_state_once():
    lengths = (40, 25, 33)  # K = 3 image trajectories of 4 x 84 x 84 stacks
    trajs = image_trajs(0, lengths=lengths)
    tr, ref = Transitions.of(trajs, spaces.Discrete(3)), two_arrays(trajs, spaces.Discrete(3))
    state = 4 * 84 * 84
    n = sum(lengths)
    assert tr.states.nbytes == (n + len(lengths)) * state  # sum(T_i + 1) states, once
    assert ref.obs.nbytes + ref.next_obs.nbytes == 2 * n * state
    assert tr.nbytes == tr.states.nbytes + tr.acts.nbytes + tr.dones.nbytes + tr.index.nbytes + tr.next_index.nbytes
    assert tr.nbytes < 0.52 * ref.nbytes  # (T + 1) / 2T of the two arrays' states, plus 16 bytes of index a step
    assert tr.states.flags.owndata  # its own array, not a view that keeps the trajectories alive


def test_concat_of_recorded_steps_keeps_its_two_arrays():
    trajs, act_space = image_trajs(3, lengths=(6, 4), hw=(6, 5)), spaces.Discrete(3)
    ref = two_arrays(trajs, act_space)
    steps = [part for rollout in rollouts(trajs, act_space) for part in rollout]
    gen = Transitions.concat(steps, act_space)
    assert isinstance(gen, Transitions)
    assert_same(gen, ref)
    rows = np.random.default_rng(0).integers(len(gen), size=7)
    assert_same(gen.take(rows), ref.take(rows))
