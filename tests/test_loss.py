"""The objectives equal the paper's formulas on known numbers."""

import math

import numpy as np
import pytest
import torch

from lerp import LerpError, pair_weight, preference_loss


def bt(w: float, rb: float, rw: float) -> float:
    # -log( exp(w rb) / (exp(w rb) + exp(w rw)) ): eq. (11) with returns scaled by w
    return -math.log(math.exp(w * rb) / (math.exp(w * rb) + math.exp(w * rw)))


def test_drex_is_eq11_softmax_cross_entropy():
    rb, rw = np.array([2.0, -1.0, 0.5]), np.array([1.0, 3.0, 0.5])
    got = preference_loss(rb, rw, np.array([0.1, 0.2, 0.0]), np.array([0.5, 0.9, 0.05]), "drex")
    assert isinstance(got, np.ndarray)
    np.testing.assert_allclose(got, [bt(1, 2, 1), bt(1, -1, 3), math.log(2)], rtol=1e-12)


def test_lerp_weight_is_inverse_sqrt_log_gap():
    got = preference_loss(np.array([3.0]), np.array([1.0]), np.array([0.1]), np.array([0.4]), "lerp")
    w = 1 / math.sqrt(math.log(0.4) - math.log(0.1))  # = 1/sqrt(log 4)
    assert got[0] == pytest.approx(bt(w, 3, 1), rel=1e-12)
    assert w == pytest.approx(1 / math.sqrt(math.log(4)))


def test_lerp_l_weight_is_linear_gap():
    got = preference_loss(np.array([3.0]), np.array([1.0]), np.array([0.1]), np.array([0.4]), "lerp-l")
    assert got[0] == pytest.approx(bt(0.3, 3, 1), rel=1e-12)


def test_eta_zero_uses_the_floor():
    got = preference_loss(np.array([1.0]), np.array([0.0]), np.array([0.0]), np.array([0.05]), "lerp",
                          eta_floor=0.01)
    w = 1 / math.sqrt(math.log(0.05) - math.log(0.01))
    assert np.isfinite(got).all()
    assert got[0] == pytest.approx(bt(w, 1, 0), rel=1e-12)
    # a different floor gives a different, documented weight
    w2 = pair_weight(torch.tensor([0.0]), torch.tensor([0.05]), "lerp", eta_floor=0.001)
    assert float(w2) == pytest.approx(1 / math.sqrt(math.log(50)))


def test_close_pairs_weigh_more_under_lerp_and_less_under_lerp_l():
    eb, ew = torch.tensor([0.85, 0.05]), torch.tensor([0.90, 0.90])
    lerp = pair_weight(eb, ew, "lerp")
    lin = pair_weight(eb, ew, "lerp-l")
    assert lerp[0] > lerp[1] and lin[0] < lin[1]


def test_torch_inputs_are_differentiable():
    rb = torch.tensor([1.0, 2.0], requires_grad=True)
    loss = preference_loss(rb, torch.tensor([0.0, 0.0]), torch.tensor([0.0, 0.1]), torch.tensor([0.5, 0.2]))
    assert isinstance(loss, torch.Tensor)
    loss.sum().backward()
    assert rb.grad is not None and (rb.grad < 0).all()  # raising the better return lowers the loss


@pytest.mark.parametrize("eb,ew", [(-0.1, 0.5), (0.2, 1.5), (float("nan"), 0.5)])
def test_eta_outside_unit_interval_is_rejected(eb, ew):
    with pytest.raises(LerpError, match=r"\[0, 1\]"):
        preference_loss(np.array([1.0]), np.array([0.0]), np.array([eb]), np.array([ew]), "drex")


def test_wrong_order_and_unknown_objective_are_rejected():
    with pytest.raises(LerpError, match="eta_worse > eta_better"):
        preference_loss(np.array([1.0]), np.array([0.0]), np.array([0.5]), np.array([0.2]), "lerp")
    with pytest.raises(LerpError, match="unknown objective"):
        preference_loss(np.array([1.0]), np.array([0.0]), np.array([0.1]), np.array([0.2]), "trex")
    with pytest.raises(LerpError, match="eta_floor"):
        preference_loss(np.array([1.0]), np.array([0.0]), np.array([0.0]), np.array([0.005]), "lerp",
                        eta_floor=0.01)


def test_less_weight_on_known_distances():
    """LESS: w = 1/sqrt(max(d / d_median, 0.05)); the distance is what the weight reads, not the noise."""
    d = np.array([1.0, 0.25, 4.0, 0.0])
    got = preference_loss(np.array([2.0] * 4), np.array([1.0] * 4), np.array([0.5, 0.5, 0.0, 0.9]),
                          np.array([0.5, 0.6, 0.95, 0.1]), "less", distance=d)
    w = [1.0, 2.0, 0.5, 1 / math.sqrt(0.05)]
    np.testing.assert_allclose(got, [bt(x, 2, 1) for x in w], rtol=1e-12)
    with pytest.raises(LerpError, match="distance"):
        preference_loss(np.array([1.0]), np.array([0.0]), np.array([0.1]), np.array([0.5]), "less")


def test_less_distances_from_snippet_features():
    """d = |phi_better - phi_worse| / sqrt(D) of the standardised (s_{t+1}, a_t) snippet means, over the median."""
    from gymnasium import spaces

    from lerp.data.pairs import PairSet
    from lerp.data.trajectories import Trajectory
    from lerp.rewards.less import pair_distances, raw_distances

    # three 4-step episodes: features constant per episode at 0, 1 and 3 (obs) with zero actions
    trajs = [Trajectory(obs=np.full((5, 1), v, np.float32), acts=np.zeros((4, 1), np.float32), rews=np.zeros(4))
             for v in (0.0, 1.0, 3.0)]
    pairs = PairSet(better=np.array([0, 0, 1]), worse=np.array([1, 2, 2]), start_better=np.zeros(3, int),
                    start_worse=np.zeros(3, int), length_better=np.full(3, 2), length_worse=np.full(3, 2),
                    eta_better=np.zeros(3), eta_worse=np.ones(3), member=np.zeros(3, int),
                    stride=np.ones(3, int))
    std = np.std(np.repeat([0.0, 1.0, 3.0], 4)) + 1e-6  # the action feature is constant: standardised to 0
    raw = raw_distances(trajs, pairs, spaces.Box(-1, 1, (1,)))
    np.testing.assert_allclose(raw, np.array([1.0, 3.0, 2.0]) / std / np.sqrt(2), rtol=1e-5)
    scaled = pair_distances(trajs, {"train": pairs}, spaces.Box(-1, 1, (1,)))["train"]
    np.testing.assert_allclose(scaled, [0.5, 1.5, 1.0], rtol=1e-5)  # median d = 2 / std / sqrt 2
