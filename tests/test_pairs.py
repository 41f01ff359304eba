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
