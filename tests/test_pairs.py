"""The fragmenter labels pairs correctly; the 'similar' split matches a known eta set."""

import numpy as np

from lerp.data.pairs import make_pairs, similar_mask
from lerp.data.trajectories import Trajectory


def trajs(lengths, etas):
    rng = np.random.default_rng(0)
    return [Trajectory(obs=rng.normal(size=(n + 1, 3)).astype(np.float32), acts=np.zeros((n, 2), np.float32),
                       rews=np.ones(n), eta=e) for n, e in zip(lengths, etas, strict=True)]


def test_pairs_prefer_the_less_noisy_snippet_and_stay_in_bounds():
    ts = trajs([100, 80, 30, 60, 120, 10], [0.0, 0.05, 0.5, 0.3, 0.95, 0.5])
    p = make_pairs(ts, 500, snippet_len=50, rng=np.random.default_rng(1), min_eta_gap=0.05, member=2)
    etas = np.array([t.eta for t in ts])
    lens = np.array([len(t) for t in ts])
    assert len(p) == 500 and (p.member == 2).all()
    assert (etas[p.better] < etas[p.worse]).all()
    np.testing.assert_array_equal(p.eta_better, etas[p.better])
    np.testing.assert_array_equal(p.eta_worse, etas[p.worse])
    expected = np.minimum(50, np.minimum(lens[p.better], lens[p.worse]))
    assert (p.length_better == expected).all() and (p.length_worse == expected).all()
    assert (p.start_better + p.length_better <= lens[p.better]).all()
    assert (p.start_worse + p.length_worse <= lens[p.worse]).all()
    assert (p.start_better >= 0).all() and (p.start_worse >= 0).all()


def test_progress_prior_and_min_gap():
    ts = trajs([200] * 6, [0.0, 0.1, 0.2, 0.5, 0.7, 0.9])
    p = make_pairs(ts, 400, snippet_len=50, rng=np.random.default_rng(2), min_eta_gap=0.3)
    assert (p.eta_worse - p.eta_better >= 0.3 - 1e-9).all()
    assert (p.start_better >= p.start_worse).all()
    q = make_pairs(ts, 400, snippet_len=50, rng=np.random.default_rng(2), progress_prior=False)
    assert (q.start_better < q.start_worse).any()


def test_pairs_are_a_function_of_the_rng_seed():
    ts = trajs([100] * 4, [0.0, 0.25, 0.5, 0.75])
    a = make_pairs(ts, 50, 20, np.random.default_rng(7))
    b = make_pairs(ts, 50, 20, np.random.default_rng(7))
    np.testing.assert_array_equal(a.start_better, b.start_better)
    np.testing.assert_array_equal(a.better, b.better)


def test_similar_split_on_known_etas():
    # |log gaps|: log(2)=.69, log(10)=2.3, log(1.5)=.41, log(95)=4.55 (floor .01), log(1.1)=.095, log(3)=1.1
    eb = np.array([0.1, 0.05, 0.2, 0.0, 0.5, 0.3])
    ew = np.array([0.2, 0.5, 0.3, 0.95, 0.55, 0.9])
    m = similar_mask(eb, ew)  # a sixth of 6 pairs: the single closest one
    np.testing.assert_array_equal(m, [False, False, False, False, True, False])
    m3 = similar_mask(eb, ew, fraction=0.5)
    np.testing.assert_array_equal(m3, [True, False, True, False, True, False])


def test_absorbing_snippets_run_into_a_fall_only():
    ts = trajs([30, 200, 40, 200], [0.9, 0.0, 0.5, 0.1])
    ts = [Trajectory(t.obs, t.acts, t.rews, terminated=k in (0, 2), eta=t.eta) for k, t in enumerate(ts)]
    p = make_pairs(ts, 600, snippet_len=50, rng=np.random.default_rng(3), absorbing=True)
    lens = np.array([len(t) for t in ts])
    assert (p.start_better + p.length_better <= lens[p.better]).all()
    assert (p.start_worse + p.length_worse <= lens[p.worse]).all()
    cut = p.length_worse < p.length_better
    assert cut.any() and np.isin(p.worse[cut], [0, 2]).all()  # only terminated episodes are cut
    full = np.isin(p.worse, [1, 3]) & np.isin(p.better, [1, 3])
    assert (p.length_better[full] == 50).all() and (p.length_worse[full] == 50).all()
    q = make_pairs(ts, 200, snippet_len=50, rng=np.random.default_rng(3), absorbing=False)
    assert (q.length_better == q.length_worse).all()


def test_strided_snippets_take_every_kth_state_and_every_consumer_reads_them():
    from lerp.analysis.metrics import snippet_sums
    from lerp.rewards.training import SnippetIndex

    ts = trajs([100, 37, 200, 60], [0.0, 0.25, 0.5, 0.95])
    ts = [Trajectory(t.obs, t.acts, t.rews, terminated=k == 1, eta=t.eta) for k, t in enumerate(ts)]
    p = make_pairs(ts, 400, snippet_len=20, rng=np.random.default_rng(4), absorbing=True, stride=4)
    lens = np.array([len(t) for t in ts])
    assert (p.stride == 4).all()
    for side in ("better", "worse"):
        which, idx, mask = p.steps(side)
        # every snippet's states lie in its episode, 4 steps apart, no more than 20 of them
        assert (np.where(mask, idx, 0) < lens[which][:, None]).all() and (mask.sum(1) <= 20).all()
        assert (np.diff(idx, axis=1)[mask[:, 1:]] == 4).all()
    untouched = ~np.isin(p.better, [1]) & ~np.isin(p.worse, [1])
    # 20 states span 77 steps: they fit in the 100- and 200-step episodes; the 60-step one holds
    # (60 - 1) // 4 + 1 = 15 at most
    short = untouched & ((p.better == 3) | (p.worse == 3))
    assert (p.length_better[short] == 15).all() and (p.length_better[untouched & ~short] == 20).all()
    # the reward trainer gathers the same states (inputs are obs[1:], one row per transition)
    index = SnippetIndex(ts, use_actions=False)
    x, m = index.gather(p, np.arange(len(p)))
    k = int(np.flatnonzero(p.length_better == 20)[0])
    b, s = p.better[k], p.start_better[k]
    np.testing.assert_array_equal(x[k, 0, :20].numpy(), ts[b].obs[1:][s:s + 77:4])
    assert m[k, 0].sum() == 20
    # and the metrics sum the per-step reward over the same steps
    step_r = [np.arange(len(t), dtype=float) for t in ts]
    better, _ = snippet_sums(step_r, p)
    assert better[k] == step_r[b][s:s + 77:4].sum()


def test_stride_one_is_the_consecutive_snippet():
    ts = trajs([100, 80, 60], [0.0, 0.5, 0.95])
    a = make_pairs(ts, 100, 20, np.random.default_rng(5))
    which, idx, mask = a.steps("better")
    np.testing.assert_array_equal(idx[mask], (a.start_better[:, None] + np.arange(20))[mask])


def test_pair_files_written_before_strides_read_as_consecutive_snippets():
    from lerp.data.pairs import PairSet

    ts = trajs([100, 80, 60], [0.0, 0.5, 0.95])
    arrays = make_pairs(ts, 30, 20, np.random.default_rng(6)).arrays("train_")
    del arrays["train_stride"]
    old = PairSet.from_arrays(arrays, "train_")
    assert (old.stride == 1).all() and len(old) == 30


def test_snippet_lengths_drawn_per_pair_between_the_two_bounds():
    """``snippet_len_max``: each pair's snippets take a length drawn uniformly from snippet_len..snippet_len_max
    (cut where an episode is shorter), the same on both sides; without it every pair has snippet_len and the
    generator draws nothing more (the pairs of a run made before the setting are unchanged)."""
    ts = trajs([400, 380, 300, 390], [0.0, 0.25, 0.5, 0.95])
    p = make_pairs(ts, 2000, snippet_len=13, rng=np.random.default_rng(5), snippet_len_max=50, stride=4)
    assert (p.length_better == p.length_worse).all()
    assert p.length_better.min() == 13 and p.length_better.max() == 50
    counts = np.bincount(p.length_better, minlength=51)[13:]
    assert counts.min() > 0.5 * counts.mean()  # about uniform over the 38 lengths
    spans = (p.length_better - 1) * 4 + 1
    assert spans.min() == 49 and spans.max() == 197  # the D-REX Atari reference's 50-200 steps, every 4th
    fixed = make_pairs(ts, 300, snippet_len=13, rng=np.random.default_rng(6), stride=4)
    same = make_pairs(ts, 300, snippet_len=13, rng=np.random.default_rng(6), stride=4, snippet_len_max=13)
    assert (fixed.length_better == 13).all()
    for k in fixed.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(fixed, k), getattr(same, k))
